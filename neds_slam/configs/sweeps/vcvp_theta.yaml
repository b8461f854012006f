# VCVP_w10 C at orbit angles of 5, 10, 15 and 20 degrees, on the Kinect-like room (45 frames, 160 x 120).
# `neds-slam sweep vcvp_theta --out runs/sweep_theta`; `neds-slam ablate vcvp_theta` runs the same rows.
description: "VCVP_w10 C: the orbit angle theta"
datasets:
  - name: kinect_160x120
    synthetic: {frames: 45, width: 160, height: 120, seed: 0, kinect: true}
overrides:
  semantics.enabled: false
  keyframes.window_size: 12
configs:
  - name: "VCVP_w10 C theta 5"
    config: synthetic
    overrides:
      pruning.views: {method: vcvp, keyframes: 10, virtual_views: C, theta_deg: 5.0}
  - name: "VCVP_w10 C theta 10"
    config: synthetic
    overrides:
      pruning.views: {method: vcvp, keyframes: 10, virtual_views: C, theta_deg: 10.0}
  - name: "VCVP_w10 C theta 15"
    config: synthetic
    overrides:
      pruning.views: {method: vcvp, keyframes: 10, virtual_views: C, theta_deg: 15.0}
  - name: "VCVP_w10 C theta 20"
    config: synthetic
    overrides:
      pruning.views: {method: vcvp, keyframes: 10, virtual_views: C, theta_deg: 20.0}
