description: "redkitchen-dev 160 x 120: colour registered to depth"
datasets:
  - name: redkitchen_160x120
    path: ../../../../shared/data/redkitchen-dev   # ../shared/data/redkitchen-dev from the repository root
    frames: "::4"
    downscale: 4
overrides:
  mapping.iterations: 30
  tracking.iterations: 40
configs:
  - name: registered
    config: estimate_a.yaml
  - name: registered colour weight 0.1
    config: estimate_a.yaml
    overrides: {tracking.color_weight: 0.1}
