# The default rig's optics (camera, projector, poses, sensor, 0.1 mm pitch) cropped to a small
# painting, for the structured-light accuracy tests.
noise_seed: 11
painting:
  seed: 21
  width_mm: 24
  height_mm: 18
  underpainting_regions: 8
  brush_strokes: 16
  knife_strokes: 4
  frame_width_mm: 3
  wall_margin_mm: 2
camera:
  intrinsics: {width: 320, height: 256, fx: 4450, fy: 4450, distortion: [-0.05, 0.02, 0, 0, 0]}
projector:
  intrinsics: {width: 448, height: 288, fx: 2600, fy: 2600}
scan:
  reflectance: false
