base: /tmp/rk/base.yaml
tracking:
  exposure_compensation: true
