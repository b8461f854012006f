description: "The real-time mode on the CPU: the synthetic room (240 x 180, 45 frames, synthetic preset, semantics off), one run at a time on both cores"
datasets:
  - name: synthetic_240x180
    synthetic: {frames: 45, width: 240, height: 180, seed: 0}
overrides:
  semantics.enabled: false
configs:
  - name: sequential
    config: synthetic
  - name: realtime
    config: synthetic
    overrides: {run.concurrent: true}
