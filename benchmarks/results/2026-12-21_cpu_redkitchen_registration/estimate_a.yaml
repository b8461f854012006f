base: tum
dataset:
  color_camera: {fx: 526.5, fy: 529.4, cx: 324.0, cy: 238.2, translation_m: [-0.038, 0.0, 0.0]}
