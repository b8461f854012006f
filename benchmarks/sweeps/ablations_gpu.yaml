# Issue 18 on a machine with several GPUs: the SCFF and VCVP ablation rows on the synthetic room at
# Replica's resolution (1200 x 680, 40 frames), two seeds: 2 x (4 + 2) = 12 runs, at least twice as many
# as the GPUs of an 8-GPU host would take at once. `bash benchmarks/ray_scaling.sh
# benchmarks/sweeps/ablations_gpu.yaml` times it through Ray (one GPU per task) against one GPU.
description: "SCFF and VCVP rows at 1200 x 680, two seeds (simulated noisy head and features for SCFF)"
datasets:
  - name: room_seed0
    synthetic: {frames: 40, width: 1200, height: 680, seed: 0}
  - name: room_seed1
    synthetic: {frames: 40, width: 1200, height: 680, seed: 1}
configs:
  - name: "Base_S (label colours, no SCFF)"
    config: replica
    overrides:
      semantics: {enabled: true, head: noisy, features: sim, representation: label_colors}
  - name: "+SCFF w/o SFE (32-d)"
    config: replica
    overrides:
      semantics: {enabled: true, head: noisy, features: sim, representation: codes, encoder: false, decoder: mlp,
                  mapping_loss: cross_entropy, spatial: none}
  - name: "+SCFF w/ SFE (32-d)"
    config: replica
    overrides:
      semantics: {enabled: true, head: noisy, features: sim, representation: codes, encoder: false, decoder: mlp,
                  mapping_loss: cross_entropy, spatial: sensor}
  - name: "+SCFF w/ SFE + encoder (3-d)"
    config: replica
    overrides:
      semantics: {enabled: true, head: noisy, features: sim, representation: codes, encoder: true, spatial: sensor}
  - name: "VCVP Base"
    config: replica
    overrides: {semantics.enabled: false, keyframes.window_size: 12}
  - name: "VCVP_w10 C"
    config: replica
    overrides:
      semantics.enabled: false
      keyframes.window_size: 12
      pruning.views: {method: vcvp, keyframes: 10, virtual_views: C}
