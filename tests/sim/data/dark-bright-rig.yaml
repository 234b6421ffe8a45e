# The default rig's optics (camera, projector, poses, 12-bit sensor, 0.1 mm pitch) on a small
# painting with much very dark (albedo 0.03) and very bright (0.9) paint, 15 % of the canvas each,
# scanned in 8 bits (about a decade of usable contrast an exposure) with a bracket of four
# exposures, each 4x the last: the short ones for the bright paint, the long ones for the dark.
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
  extreme_paint_fraction: 0.15
camera:
  intrinsics: {width: 320, height: 256, fx: 4450, fy: 4450, distortion: [-0.05, 0.02, 0, 0, 0]}
projector:
  intrinsics: {width: 448, height: 288, fx: 2600, fy: 2600}
scan:
  reflectance: false
  geometry_exposures_us: [8000, 30000, 120000, 480000]
  pixel_format: BayerRG8    # an 8-bit stream, as most UVC and many machine-vision cameras give
