base: /tmp/rk/base.yaml
tracking:
  iterations: 200
