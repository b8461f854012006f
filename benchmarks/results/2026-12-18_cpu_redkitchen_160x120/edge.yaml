base: base.yaml
map:
  depth_edge_threshold: 0.1
