base: base.yaml
tracking:
  camera_frame_steps: true
