description: "redkitchen-dev 320 x 240 (every 2nd frame): colour registered to depth (calibrate-color's estimate)"
datasets:
  - name: redkitchen_320x240
    path: ../../../../shared/data/redkitchen-dev   # ../shared/data/redkitchen-dev from the repository root
    frames: "::2"
    downscale: 2
overrides:
  mapping.iterations: 30
  tracking.iterations: 40
configs:
  - name: registered
    config: estimate_b.yaml
