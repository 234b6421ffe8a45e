devices:
  camera: {driver: sim, rig: rig.yaml, serial: CAM}
  projector: {driver: sim, rig: rig.yaml}
  arm: {driver: sim, rig: rig.yaml}
scan:
  phase_steps: 4
scan:
  phase_steps: 8
storage: {margin_mb: 1}
