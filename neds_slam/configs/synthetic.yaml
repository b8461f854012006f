# The built-in synthetic room on a CPU (2 cores, Warp's single-threaded CPU kernels): fewer iterations,
# mapping every other frame, so the default scene (60 frames, 320 x 240) runs in minutes.
base: replica
name: synthetic
tracking:
  iterations: 30
mapping:
  iterations: 20
  every: 2
keyframes:
  every: 4
  window_size: 8
run:
  eval_stride: 5
