# The default rig (etc/sim-rig.yaml: its optics, poses, sensor, noise, 0.1 mm pitch and the density
# of its relief) cropped to a 48 x 36 mm painting, for the structured-light accuracy goals.
noise_seed: 7
painting:
  seed: 17
  width_mm: 48
  height_mm: 36
  brush_strokes: 25       # 110 on 100 x 75 mm
  knife_strokes: 4        # 16 on 100 x 75 mm
camera:
  intrinsics: {width: 640, height: 512, fx: 4450, fy: 4450, distortion: [-0.05, 0.02, 0, 0, 0]}
projector:
  intrinsics: {width: 640, height: 400, fx: 2600, fy: 2600}
scan:
  reflectance: false
