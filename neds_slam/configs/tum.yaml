# TUM RGB-D: SplaTAM's TUM settings (more tracking iterations for the real sensor's noise and motion blur).
base: replica
name: tum
tracking:
  iterations: 200
  lr_rotation: 0.002
  lr_translation: 0.002
  # Pose steps about the camera's own centre: a real sequence's world origin is often a metre or more
  # from the camera, and world-frame steps couple rotation with translation by that distance. Measured
  # on 7-Scenes redkitchen (docs/benchmarks.md, "Real data"); off in the synthetic presets, whose rates
  # were tuned without it.
  camera_frame_steps: true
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
