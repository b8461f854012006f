base: tum
run:
  progress: false
dataset:
  color_camera: {fx: 510.7, fy: 507.2, cx: 319.55, cy: 240.0, translation_m: [-0.0226, 0.0, 0.0]}
tracking:
  iterations: 40
mapping:
  iterations: 30
