description: "Early exit of tracking on redkitchen-dev (every 4th frame, 160 x 120), TUM preset at 40 / 30 iterations"
datasets:
  - name: redkitchen_160x120
    path: ../../../../shared/data/redkitchen-dev   # ../shared/data/redkitchen-dev from the repository root
    frames: "::4"
    downscale: 4
overrides:
  tracking.iterations: 40
  mapping.iterations: 30
configs:
  - name: all iterations
    config: tum
  - name: converge_window 10
    config: tum
    overrides: {tracking.converge_window: 10}
  - name: converge_window 5
    config: tum
    overrides: {tracking.converge_window: 5}
