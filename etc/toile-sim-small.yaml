# toiled on the small simulated rig (sim-rig-small.yaml): its standard scan, its calibration
# plans and its targets. The README's walkthrough and the CI run it; etc/toile-sim.yaml is the
# full-size rig.
devices:
  camera: {driver: sim, rig: sim-rig-small.yaml, serial: SIM-CAM-SMALL}
  projector: {driver: sim, rig: sim-rig-small.yaml}
  arm: {driver: sim, rig: sim-rig-small.yaml}

scan:                       # sim-rig-small.yaml's plan: a bracket under the codes, 24 lamps
  geometry_exposures_us: [4000, 12000]
  reflectance_exposures_us: [5000]
  phase_steps: 4
  rings:
    - {elevation_deg: 20, count: 8}
    - {elevation_deg: 40, count: 8, azimuth_offset_deg: 22.5}
    - {elevation_deg: 60, count: 5}
    - {elevation_deg: 80, count: 3}

plans:                      # the simulator places the rig file's targets
  calibration:
    poses: 12
    exposures_us: [20000]
    board: {type: charuco, squares_x: 6, squares_y: 5, square_mm: 3.3, marker_mm: 2.5}
  arm: {sphere_positions: 3, sphere_radius_mm: 5}

storage:
  margin_mb: 16

processing:
  figures: true             # every stage's pictures in SESSION/products/figures/
  heightfield:               # the canvas inside its frame, reported when it differs; the frame's
    canvas: {expected_size_mm: [20, 15], max_relief_mm: 3}   # lip is only 3.7 mm
