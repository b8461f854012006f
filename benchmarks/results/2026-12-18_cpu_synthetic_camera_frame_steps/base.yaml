base: synthetic
semantics:
  enabled: false
run:
  progress: false
