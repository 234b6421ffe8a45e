# The small simulated rig: a 20 x 15 mm painting seen by a 200 x 160 camera (tests/sim/data/
# small-rig.yaml with a hemisphere of 24 lamp positions and the sphere in three places). The
# README's walkthrough runs on it in minutes, and toile demo in CI; etc/toile-sim-small.yaml is
# toiled's configuration for it.
noise_seed: 3
ambient_irradiance: 0.05
painting:
  seed: 5
  width_mm: 20
  height_mm: 15
  pitch_mm: 0.1
  underpainting_regions: 6
  brush_strokes: 12
  knife_strokes: 3
  frame_width_mm: 3
  frame_height_mm: 6
  wall_depth_mm: 10
  wall_margin_mm: 2
camera:
  intrinsics: {width: 200, height: 160, fx: 3400, fy: 3400, distortion: [-0.05, 0.02, 0, 0, 0]}
  pose: {position_mm: [0, 0, 470], look_at_mm: [0, 0, 0], up: [0, 1, 0]}
  samples_per_pixel: 4
projector:
  intrinsics: {width: 256, height: 160, fx: 1000, fy: 1000}
  pose: {position_mm: [160, 0, 430], look_at_mm: [0, 0, 0], up: [0, 1, 0]}
arm:
  radius_mm: 400
  speed_deg_s: 3600
  acceleration_deg_s2: 36000
  settle_ms: 10
targets:
  board: {type: charuco, squares_x: 6, squares_y: 5, square_mm: 3.3, marker_mm: 2.5}
  sphere_center_mm: [0, 0, 6]
  sphere_radius_mm: 5
  white_target_size_mm: 30
  sphere_positions_mm: [[0, 0, 6], [6, -3, 6], [-6, 3, 6]]
scan:
  geometry_exposures_us: [4000, 12000]   # a bracket: the demo camera has 8 bits
  reflectance_exposures_us: [5000]
  phase_steps: 4
  rings:                    # 24 lamp positions: every 8th held out, 21 fitted
    - {elevation_deg: 20, count: 8}
    - {elevation_deg: 40, count: 8, azimuth_offset_deg: 22.5}
    - {elevation_deg: 60, count: 5}
    - {elevation_deg: 80, count: 3}
