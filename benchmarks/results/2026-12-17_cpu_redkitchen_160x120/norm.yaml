base: /tmp/rk/base.yaml
tracking:
  normalise_loss: true
