name: rk_poses3_m
dataset:
  type: auto
  start: 0
  stop: null
  stride: 4
  downscale: 4.0
  fx: null
  fy: null
  cx: null
  cy: null
  depth_scale: null
  max_depth_m: null
  max_time_difference_s: 0.08
  color_camera:
    fx: 526.5
    fy: 522.84
    cx: 319.55
    cy: 240.0
    width: null
    height: null
    translation_m:
    - -0.0226
    - 0.0
    - 0.0
    rotation: null
map:
  feature_dim: 0
  with_labels: false
  init_pixel_stride: 1
  initial_opacity: 0.5
  radius_scale: 1.0
  depth_edge_threshold: 0.0
tracking:
  iterations: 40
  lr_rotation: 0.002
  lr_translation: 0.002
  lr_final_fraction: 1.0
  silhouette_threshold: 0.99
  color_weight: 0.5
  depth_weight: 1.0
  normalise_depth: true
  normalise_loss: false
  depth_noise_weighting: false
  exposure_compensation: false
  lr_exposure: 0.01
  camera_frame_steps: true
  constant_velocity: true
  divergence_translation_m: 0.25
  divergence_rotation_deg: 25.0
  recovery_iterations: 100
  converge_window: 0
  converge_fraction: 0.1
  coarse_iterations: 0
  coarse_factor: 2
  icp:
    levels: 0
    iterations: 6
    max_distance_m: 0.1
    max_normal_angle_deg: 30.0
    huber_m: 0.01
    edge_fraction: 0.05
    alpha_threshold: 0.95
    damping: 0.0001
    min_inlier_fraction: 0.3
  log_every: 0
mapping:
  iterations: 30
  reset_adam_per_call: false
  every: 1
  lr:
    means: 0.0001
    log_radii: 0.001
    opacity_logits: 0.05
    colors: 0.0025
    features: 0.0025
  color_weight: 0.5
  depth_weight: 1.0
  depth_noise_weighting: false
  ssim_lambda: 0.8
  prune_every: 0
  first_frame_iterations: 0
  poses:
    enabled: true
    lr_rotation: 0.003
    lr_translation: 0.003
  final_iterations: 0
keyframes:
  mode: interval
  every: 5
  min_overlap: 0.85
  max_gap: 10
  window_size: 20
  keep_on_device: false
  overlap_samples: 1600
loops:
  enabled: false
  min_separation: 10
  min_matches: 40
  candidates: 3
  min_inlier_fraction: 0.6
  max_rms_m: 0.02
  max_correction_m: 0.5
  odometry_sigma_rotation: 0.01
  odometry_sigma_translation: 0.01
  loop_sigma_rotation: 0.005
  loop_sigma_translation: 0.005
densify:
  silhouette_threshold: 0.5
  depth_error_threshold: 50.0
  depth_error_mode: median_multiple
  pixel_stride: 1
pruning:
  min_opacity: 0.005
  max_radius_scene_fraction: 0.1
  views:
    method: none
    virtual_views: C
    theta_deg: 10.0
    keyframes: 10
    visible_weight: 0.1
    hidden_fraction: 0.1
    frame_margin: 0.02
    fade_to: 0.001
semantics:
  enabled: false
  head: gt
  features: none
  spatial: sensor
  representation: codes
  encoder: true
  code_dim: 3
  decoder: code_book
  code_book: auto
  mapping_loss: code_book_l1
  readout: gaussian_classes
  loss_weight: 0.05
  scff_iterations: 50
  scff_lr: 0.001
  codec_lr: 0.01
  balanced_classes: true
  label_smoothing: 0.1
  code_penalty: 0.01
  scff_crop_px: 128
  decoder_lr: 0.001
  replay_keyframes: 8
  decoder_hidden: 32
  num_classes: null
  dinov2_model: facebook/dinov2-small
  depth_anything_model: depth-anything/Depth-Anything-V2-Small-hf
  sim_patch_px: 14
  noisy:
    seed: 0
    object_flip_probability: 0.25
    region_flips: 2
    region_radius_fraction: 0.08
    boundary_px: 3.0
run:
  check_frames: true
  checkpoint_every_keyframes: 5
  eval_stride: 1
  grid_frames: 4
  progress: false
  lpips_weights: null
  seed: 0
  concurrent: false
  warmup: true
