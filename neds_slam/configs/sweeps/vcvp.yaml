# The paper's Table 5 (VCVP ablation) on the built-in room, 45 frames at 160 x 120, clean and with the
# Kinect-like sensor (flying pixels, holes, depth noise, pose jitter): Base, VCVP on 5 and 10 keyframes of
# the window with the virtual views of configuration A, B and C, and the RCVP baseline. Semantics off (the
# paper's Base is the plain dense SLAM) and a 12-keyframe window, so that w10 checks ten keyframes.
# `neds-slam sweep vcvp --out runs/sweep_vcvp`; `neds-slam ablate vcvp` runs the same rows
# (neds_slam/sweeps/ablation.py reads them from here).
description: "VCVP ablation (the paper's Table 5)"
datasets:
  - name: room_160x120
    synthetic: {frames: 45, width: 160, height: 120, seed: 0}
  - name: kinect_160x120
    synthetic: {frames: 45, width: 160, height: 120, seed: 0, kinect: true}
overrides:
  semantics.enabled: false
  keyframes.window_size: 12
configs:
  - name: "Base"
    config: synthetic
    overrides:
      pruning.views: {method: none}
  - name: "VCVP_w5 A"
    config: synthetic
    overrides:
      pruning.views: {method: vcvp, keyframes: 5, virtual_views: A}
  - name: "VCVP_w5 B"
    config: synthetic
    overrides:
      pruning.views: {method: vcvp, keyframes: 5, virtual_views: B}
  - name: "VCVP_w5 C"
    config: synthetic
    overrides:
      pruning.views: {method: vcvp, keyframes: 5, virtual_views: C}
  - name: "VCVP_w10 A"
    config: synthetic
    overrides:
      pruning.views: {method: vcvp, keyframes: 10, virtual_views: A}
  - name: "VCVP_w10 B"
    config: synthetic
    overrides:
      pruning.views: {method: vcvp, keyframes: 10, virtual_views: B}
  - name: "VCVP_w10 C"
    config: synthetic
    overrides:
      pruning.views: {method: vcvp, keyframes: 10, virtual_views: C}
  - name: "RCVP"
    config: synthetic
    overrides:
      pruning.views: {method: rcvp, keyframes: 10}
