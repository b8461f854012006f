base: tum
dataset:
  stride: 2
  downscale: 2.0
tracking:
  iterations: 40
mapping:
  iterations: 30
run:
  progress: false
