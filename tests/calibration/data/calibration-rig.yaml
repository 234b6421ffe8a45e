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
