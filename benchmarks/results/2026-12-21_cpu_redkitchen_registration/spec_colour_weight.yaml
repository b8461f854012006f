description: "redkitchen-dev 160 x 120: tracking colour weight"
datasets:
  - name: redkitchen_160x120
    path: ../../../../shared/data/redkitchen-dev   # ../shared/data/redkitchen-dev from the repository root
    frames: "::4"
    downscale: 4
overrides:
  mapping.iterations: 30
configs:
  - name: colour weight 0.1
    config: tum
    overrides: {tracking.iterations: 40, tracking.color_weight: 0.1}
  - name: depth only
    config: tum
    overrides: {tracking.iterations: 40, tracking.color_weight: 0.0}
