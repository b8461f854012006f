base: tum
dataset:
  # `neds-slam calibrate-color ../shared/data/redkitchen-dev` (2026-12-21)
  color_camera: {fx: 526.5, fy: 522.84, cx: 318.75, cy: 240.0, translation_m: [-0.0202, 0.0, 0.0]}
