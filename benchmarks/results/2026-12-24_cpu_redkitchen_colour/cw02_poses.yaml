base: tum
run:
  progress: false
dataset:
  color_camera: {fx: 526.5, fy: 522.84, cx: 319.55, cy: 240.0, translation_m: [-0.0226, 0.0, 0.0]}
tracking:
  iterations: 40
  color_weight: 0.2
mapping:
  iterations: 30
  poses: {enabled: true}
