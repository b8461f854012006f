base: /tmp/rk/lr.yaml
mapping:
  iterations: 60
