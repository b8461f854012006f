base: tum
dataset:
  # `neds-slam calibrate-color ../shared/data/redkitchen-dev` of 2026-12-21 (12 frames, fy free), the GPU runs' camera
  color_camera: {fx: 526.5, fy: 522.84, cx: 319.55, cy: 240.0, translation_m: [-0.0226, 0.0, 0.0]}
