base: base.yaml
tracking:
  depth_noise_weighting: true
mapping:
  depth_noise_weighting: true
