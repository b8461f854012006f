base: /tmp/rk/base.yaml
tracking:
  lr_translation: 0.01
  lr_rotation: 0.008
  lr_final_fraction: 0.1
