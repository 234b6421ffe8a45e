# toiled's embedded default: the simulated rig of sim-rig.yaml, its standard scan.
# A real rig names its drivers here instead (docs/devices.md); unknown keys are errors.
devices:
  camera: {driver: sim, rig: sim-rig.yaml, serial: SIM-CAM-1}
  projector: {driver: sim, rig: sim-rig.yaml}
  arm: {driver: sim, rig: sim-rig.yaml}

# calibration: rig-calibration.yaml   # a real rig's (toile calibrate writes it); the simulated
#                                     # camera writes its exact one into each session's truth/

scan:                       # the plan: structured light at each exposure, then the hemisphere
  geometry_exposures_us: [6000, 36000]
  reflectance_exposures_us: [3000, 20000]
  pixel_format: BayerRG12
  phase_steps: 8
  phase_period_px: 8
  rings:
    - {elevation_deg: 10, count: 12}
    - {elevation_deg: 22, count: 12, azimuth_offset_deg: 15}
    - {elevation_deg: 35, count: 12}
    - {elevation_deg: 48, count: 10, azimuth_offset_deg: 18}
    - {elevation_deg: 60, count: 8}
    - {elevation_deg: 72, count: 6, azimuth_offset_deg: 30}
    - {elevation_deg: 80, count: 4, azimuth_offset_deg: 45}

plans:                      # toiled --plan calibration|arm|radiometry (the simulator places the targets)
  calibration: {poses: 12, exposures_us: [20000]}   # board: sim-rig.yaml's 9 x 7 ChArUco, the default
  arm: {sphere_positions: 3, sphere_radius_mm: 12.5}
  radiometry: {white_target_albedo: 0.99}

storage:
  margin_mb: 256            # free space kept beyond the scan's estimate

recovery:
  reconnect_timeout_ms: 10000   # a device that went away is waited for this long
  reconnects_per_call: 3

processing:                 # once a scan is complete: decode, heightfield and boxes, reflectance
  after_scan: true          # fit and digital copy, into SESSION/products/ (docs/daemon.md)
  figures: false            # PNG pictures of every stage into SESSION/products/figures/
  jobs: {workers: 1, max_pending: 16}
