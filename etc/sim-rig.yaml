# The simulated rig: the embedded default of Toile (docs/simulation.md).
# Every pose is in the rig frame: z up from the table, millimetres. Every key has a default;
# this file lists the ones worth knowing. Unknown keys are errors.

noise_seed: 1               # sensor noise and sample jitter; same seed, same bytes
ambient_irradiance: 0.05    # stray light on every surface, W/m^2

painting:                   # the synthetic painting, generated from its seed
  seed: 1
  width_mm: 100             # canvas inside the frame
  height_mm: 75
  pitch_mm: 0.1             # ground-truth grid
  weave_amplitude_mm: 0.03
  brush_strokes: 110        # impasto 0.2-2 mm
  impasto_min_mm: 0.2
  impasto_max_mm: 2.0
  knife_strokes: 16         # flat plateaus with sharp edges
  extreme_paint_fraction: 0.08   # canvas area of albedo-0.03 paint, and of albedo-0.9 paint
  frame_width_mm: 10
  frame_height_mm: 15       # the frame stands this far above the canvas
  wall_depth_mm: 25         # the wall behind

placement:                  # where the painting lies in the rig
  offset_mm: [0, 0]
  tilt_deg: 0
  rotation_deg: 0

camera:
  intrinsics: {width: 1280, height: 1024, fx: 4450, fy: 4450, distortion: [-0.05, 0.02, 0, 0, 0]}
  pose: {position_mm: [0, 0, 470], look_at_mm: [0, 0, 0], up: [0, 1, 0]}
  samples_per_pixel: 4      # stratified supersampling
  sensor:
    bit_depth: 12
    color: true
    full_well_e: 20000
    read_noise_e: 3
    dark_level_dn: 64
    electrons_per_radiance_us: 0.08
    gamma: 1.0              # 2.2 for a UVC-like camera's encoded output

projector:
  intrinsics: {width: 1280, height: 800, fx: 2600, fy: 2600}
  pose: {position_mm: [160, 0, 430], look_at_mm: [0, 0, 0], up: [0, 1, 0]}
  intensity_w_sr: 5
  black_level: 0.002
  blur_px: 0.3

arm:                        # lamp on a radius about a pivot; commanded az/el -> lamp position
  pivot_mm: [0, 0, 0]
  radius_mm: 400
  lamp_intensity_w_sr: 10
  speed_deg_s: 90
  acceleration_deg_s2: 360
  settle_ms: 150
  limits: {azimuth_min_deg: -180, azimuth_max_deg: 180, elevation_min_deg: 5, elevation_max_deg: 90}

targets:                    # placed in the scene by calibration plans
  board: {type: charuco, squares_x: 9, squares_y: 7, square_mm: 10, marker_mm: 7, dictionary: DICT_5X5_100}
  sphere_center_mm: [0, 0, 15]
  sphere_radius_mm: 12.5
  white_target_size_mm: 80

scan:                       # the standard captures of `toile sim scan`
  geometry_exposures_us: [6000, 36000]   # short: bright paint; long: dark paint (bright saturates)
  reflectance_exposures_us: [3000, 20000]
  pixel_format: BayerRG12
  phase_steps: 8
  phase_period_px: 8
  rings:                    # 64 lamp positions, 10 to 80 degrees of elevation
    - {elevation_deg: 10, count: 12}
    - {elevation_deg: 22, count: 12, azimuth_offset_deg: 15}
    - {elevation_deg: 35, count: 12}
    - {elevation_deg: 48, count: 10, azimuth_offset_deg: 18}
    - {elevation_deg: 60, count: 8}
    - {elevation_deg: 72, count: 6, azimuth_offset_deg: 30}
    - {elevation_deg: 80, count: 4, azimuth_offset_deg: 45}
