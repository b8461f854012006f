# TUM RGB-D: SplaTAM's TUM settings (more tracking iterations for the real sensor's noise and motion blur).
base: replica
name: tum
tracking:
  iterations: 200
  lr_rotation: 0.002
  lr_translation: 0.002
mapping:
  iterations: 30
  lr:
    means: 0.0001
    log_radii: 0.001
    opacity_logits: 0.05
    colors: 0.0025
    features: 0.0025
keyframes:
  window_size: 20
