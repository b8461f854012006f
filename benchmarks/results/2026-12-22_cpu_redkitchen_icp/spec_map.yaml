description: "redkitchen-dev 160 x 120 (every 4th frame): the map's geometry as the tracker sees it (Gaussian size and opacity, depth edges)"
datasets:
  - name: redkitchen_160x120
    path: ../../../../shared/data/redkitchen-dev   # ../shared/data/redkitchen-dev from the repository root
    frames: "::4"
    downscale: 4
overrides:
  mapping.iterations: 30
  tracking.iterations: 40
configs:
  - name: half-pixel opaque Gaussians
    config: estimate_b.yaml
    overrides: {map.radius_scale: 0.5, map.initial_opacity: 0.9}
  - name: no Gaussians at depth edges
    config: estimate_b.yaml
    overrides: {map.depth_edge_threshold: 0.05}
