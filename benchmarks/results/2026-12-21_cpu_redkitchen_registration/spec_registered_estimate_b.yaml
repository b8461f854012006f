description: "redkitchen-dev 160 x 120: calibrate-color's estimate; coarse-to-fine tracking"
datasets:
  - name: redkitchen_160x120
    path: ../../../../shared/data/redkitchen-dev   # ../shared/data/redkitchen-dev from the repository root
    frames: "::4"
    downscale: 4
overrides:
  mapping.iterations: 30
  tracking.iterations: 40
configs:
  - name: registered (estimate)
    config: estimate_b.yaml
  - name: registered (estimate) 40 coarse + 40
    config: estimate_b.yaml
    overrides: {tracking.coarse_iterations: 40}
