base: tum
dataset:
  # `neds-slam calibrate-color ../shared/data/redkitchen-dev` of 2026-12-22 (40 frames, square pixels, ridge search, refine)
  color_camera: {fx: 526.07, fy: 526.07, cx: 321.19, cy: 239.86, translation_m: [-0.0285, 0.0, 0.0]}
