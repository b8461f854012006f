base: /tmp/rk/base.yaml
tracking:
  iterations: 100
  lr_translation: 0.005
  lr_rotation: 0.004
