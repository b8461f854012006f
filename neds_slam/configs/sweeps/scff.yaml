# The paper's Table 6 (SCFF ablation) on the built-in synthetic room, 45 frames at 240 x 180, with the
# simulated noisy segmentation head and simulated features (neither is a pretrained model; see
# docs/semantics.md). `neds-slam sweep scff --out runs/sweep_scff`; `neds-slam ablate scff` runs the same
# rows (neds_slam/sweeps/ablation.py reads them from here).
description: "SCFF ablation (the paper's Table 6), simulated noisy head and simulated features"
datasets:
  - name: synthetic_240x180
    synthetic: {frames: 45, width: 240, height: 180, seed: 0}
configs:
  - name: "Base_S (label colours, no SCFF)"
    config: synthetic
    overrides:
      semantics: {enabled: true, head: noisy, features: sim, representation: label_colors}
  - name: "+SCFF w/o SFE (32-d)"
    config: synthetic
    overrides:
      semantics: {enabled: true, head: noisy, features: sim, representation: codes, encoder: false, decoder: mlp,
                  mapping_loss: cross_entropy, spatial: none}
  - name: "+SCFF w/ SFE (32-d)"
    config: synthetic
    overrides:
      semantics: {enabled: true, head: noisy, features: sim, representation: codes, encoder: false, decoder: mlp,
                  mapping_loss: cross_entropy, spatial: sensor}
  - name: "+SCFF w/ SFE + encoder (3-d)"
    config: synthetic
    overrides:
      semantics: {enabled: true, head: noisy, features: sim, representation: codes, encoder: true, spatial: sensor}
