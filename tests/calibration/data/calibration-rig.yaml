# The default rig's geometry (etc/sim-rig.yaml: poses, distortion, sensor, noise) at a quarter
# of the pixels, for the calibration goals: camera 640 x 512 and projector 640 x 400 with half
# the focal lengths (the same fields of view), a small painting under the board.
noise_seed: 11
painting:
  seed: 5
  width_mm: 48
  height_mm: 36
  brush_strokes: 25
  knife_strokes: 4
camera:
  intrinsics: {width: 640, height: 512, fx: 2225, fy: 2225, distortion: [-0.05, 0.02, 0, 0, 0]}
projector:
  intrinsics: {width: 640, height: 400, fx: 1300, fy: 1300}
calibration_scan:
  exposures_us: [20000]
scan:
  reflectance: false
arm:                        # a pivot off the rig's origin, turned and tilted; joints with offsets
  pivot_mm: [4, -6, -25]    # and scales, the lamp beyond the radius
  pivot_rotation: [0.012, -0.018, 0.35]
  radius_mm: 400
  azimuth_offset_deg: 2.5
  elevation_offset_deg: -1.5
  azimuth_scale: 1.008
  elevation_scale: 0.985
  lamp_offset_mm: 6
  speed_deg_s: 3600         # the tests' arm moves fast
  acceleration_deg_s2: 36000
  settle_ms: 5
