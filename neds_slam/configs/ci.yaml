# The tiniest end-to-end setting, for CI on a CPU (well under a minute of SLAM).
base: synthetic
name: ci
dataset:
  stop: 12
  downscale: 3.0
tracking:
  iterations: 10
mapping:
  iterations: 10
  final_iterations: 0
run:
  eval_stride: 3
  checkpoint_every_keyframes: 2
