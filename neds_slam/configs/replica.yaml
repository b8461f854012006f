# The NEDS-SLAM paper's Replica settings (Ji et al.), SplaTAM's where the paper is silent.
name: replica
tracking:
  iterations: 60          # paper
  lr_rotation: 0.0005     # paper: 0.0005 for the pose
  lr_translation: 0.0005
  silhouette_threshold: 0.99
  color_weight: 0.5
  depth_weight: 1.0
mapping:
  iterations: 40          # paper
  every: 1
  lr:
    # The paper's 0.005 for the Gaussian parameters goes to the appearance/shape quantities; positions (metres)
    # and opacity logits keep SplaTAM's rates, since a 5 mm Adam step would tear millimetre-sized Gaussians apart.
    means: 0.0001
    log_radii: 0.005
    opacity_logits: 0.05
    colors: 0.005
    features: 0.005
  color_weight: 0.5
  depth_weight: 1.0
  ssim_lambda: 0.8
keyframes:
  every: 5
  window_size: 24
densify:
  silhouette_threshold: 0.5
  depth_error_threshold: 50.0
  depth_error_mode: median_multiple
pruning:
  min_opacity: 0.005
  max_radius_scene_fraction: 0.1
