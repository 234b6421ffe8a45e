2
img_000.png 1e-9 0 0
img_001.png nan 0 1
