# The tiniest end-to-end setting, for CI on a CPU (a minute or two).
base: synthetic
name: ci
dataset:
  stop: 12
tracking:
  iterations: 15
mapping:
  iterations: 10
run:
  eval_stride: 3
  checkpoint_every_keyframes: 2
