# ScanNet: the paper's 0.001 learning rate for the Gaussian parameters, SplaTAM's ScanNet iteration counts.
base: replica
name: scannet
tracking:
  iterations: 200
mapping:
  iterations: 30
  lr:
    log_radii: 0.001
    colors: 0.001
    features: 0.001
keyframes:
  window_size: 10
