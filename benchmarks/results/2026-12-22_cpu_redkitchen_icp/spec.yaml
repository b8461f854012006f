description: "redkitchen-dev 160 x 120 (every 4th frame): geometric tracking (point-to-plane ICP) before the photometric refinement"
datasets:
  - name: redkitchen_160x120
    path: ../../../../shared/data/redkitchen-dev   # ../shared/data/redkitchen-dev from the repository root
    frames: "::4"
    downscale: 4
overrides:
  mapping.iterations: 30
  tracking.iterations: 40
configs:
  - name: icp 3 levels gated + 40
    config: estimate_b.yaml
    overrides: {tracking.icp.levels: 3}
  - name: icp 2 levels gated + 40
    config: estimate_b.yaml
    overrides: {tracking.icp.levels: 2}
