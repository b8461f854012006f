base: /tmp/rk/it100lr.yaml
mapping:
  iterations: 60
