description: "Early exit of tracking on the synthetic room (240 x 180, 45 frames, semantics off)"
datasets:
  - name: synthetic_240x180
    synthetic: {frames: 45, width: 240, height: 180, seed: 0}
overrides:
  semantics.enabled: false
configs:
  - name: all iterations
    config: synthetic
  - name: converge_window 10
    config: synthetic
    overrides: {tracking.converge_window: 10}
  - name: converge_window 5
    config: synthetic
    overrides: {tracking.converge_window: 5}
