description: "redkitchen-dev 160 x 120 (every 4th frame): the colour camera of calibrate-color before and after 2026-12-22"
datasets:
  - name: redkitchen_160x120
    path: ../../../../shared/data/redkitchen-dev   # ../shared/data/redkitchen-dev from the repository root
    frames: "::4"
    downscale: 4
overrides:
  mapping.iterations: 30
  tracking.iterations: 40
configs:
  - name: estimate of 2026-12-21
    config: estimate_2026-12-21.yaml
  - name: estimate of 2026-12-22
    config: estimate_2026-12-22.yaml
