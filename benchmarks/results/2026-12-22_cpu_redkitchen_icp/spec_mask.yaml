description: "redkitchen-dev 160 x 120 (every 4th frame): the tracking loss's silhouette mask"
datasets:
  - name: redkitchen_160x120
    path: ../../../../shared/data/redkitchen-dev   # ../shared/data/redkitchen-dev from the repository root
    frames: "::4"
    downscale: 4
overrides:
  mapping.iterations: 30
  tracking.iterations: 40
configs:
  - name: silhouette 0.9
    config: estimate_2026-12-21.yaml
    overrides: {tracking.silhouette_threshold: 0.9}
  - name: silhouette 0.999
    config: estimate_2026-12-21.yaml
    overrides: {tracking.silhouette_threshold: 0.999}
