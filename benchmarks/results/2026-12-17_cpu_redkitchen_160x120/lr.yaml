base: /tmp/rk/base.yaml
tracking:
  lr_translation: 0.005
  lr_rotation: 0.004
