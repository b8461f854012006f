base: /tmp/rk/lr.yaml
mapping:
  reset_adam_per_call: true
