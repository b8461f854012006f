name: replica
dataset:
  type: auto
  start: 0
  stop: null
  stride: 1
  downscale: 1.0
  fx: null
  fy: null
  cx: null
  cy: null
  depth_scale: null
  max_depth_m: null
  max_time_difference_s: 0.08
map:
  feature_dim: 0
  with_labels: false
  init_pixel_stride: 1
  initial_opacity: 0.5
  radius_scale: 1.0
tracking:
  iterations: 60
  lr_rotation: 0.0005
  lr_translation: 0.0005
  lr_final_fraction: 1.0
  silhouette_threshold: 0.99
  color_weight: 0.5
  depth_weight: 1.0
  normalise_depth: true
  constant_velocity: true
  divergence_translation_m: 0.25
  divergence_rotation_deg: 25.0
  log_every: 0
mapping:
  iterations: 40
  every: 1
  lr:
    means: 0.0001
    log_radii: 0.005
    opacity_logits: 0.05
    colors: 0.005
    features: 0.005
  color_weight: 0.5
  depth_weight: 1.0
  ssim_lambda: 0.8
  prune_every: 0
  first_frame_iterations: 0
  final_iterations: 0
keyframes:
  every: 5
  window_size: 24
  keep_on_device: false
  overlap_samples: 1600
densify:
  silhouette_threshold: 0.5
  depth_error_threshold: 50.0
  depth_error_mode: median_multiple
  pixel_stride: 1
pruning:
  min_opacity: 0.005
  max_radius_scene_fraction: 0.1
run:
  checkpoint_every_keyframes: 5
  eval_stride: 1
  grid_frames: 4
  progress: false
  lpips_weights: null
  seed: 0
  warmup: true
