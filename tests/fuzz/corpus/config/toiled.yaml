devices:
  camera: {driver: sim, rig: rig.yaml, serial: CAM}
  projector: {driver: sim, rig: rig.yaml}
  arm: {driver: sim, rig: rig.yaml}
scan:
  geometry_exposures_us: [4000]
  reflectance_exposures_us: [5000]
  phase_steps: 4
  rings: [{elevation_deg: 40, count: 6}]
storage: {margin_mb: 1}
processing: {after_scan: false}
