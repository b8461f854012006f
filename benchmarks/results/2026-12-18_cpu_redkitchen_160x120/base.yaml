base: tum
dataset:
  stride: 4
  downscale: 4.0
tracking:
  iterations: 40
mapping:
  iterations: 30
run:
  progress: false
