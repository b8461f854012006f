description: "redkitchen-dev 160 x 120 (every 4th frame): is the 3 % shorter motion the loss's or the map's"
datasets:
  - name: redkitchen_160x120
    path: ../../../../shared/data/redkitchen-dev   # ../shared/data/redkitchen-dev from the repository root
    frames: "::4"
    downscale: 4
overrides:
  mapping.iterations: 30
  tracking.iterations: 40
configs:
  - name: normalised loss
    config: estimate_b.yaml
    overrides: {tracking.normalise_loss: true}
  - name: mapping 60
    config: estimate_b.yaml
    overrides: {mapping.iterations: 60}
