# The built-in synthetic room (examples/run_replica.py makes it at 240 x 180, 45 frames) on a CPU with
# 2 cores: about 5 minutes. Tuned at 160 x 120 and checked at 240 x 180; see docs/slam.md.
base: replica
name: synthetic
map:
  # Half-pixel Gaussians at 0.9 opacity: at this resolution a one-pixel radius blends each pixel with its
  # neighbours, and grazing surfaces (the floor) then read several cm nearer than they are.
  radius_scale: 0.5
  initial_opacity: 0.9
tracking:
  iterations: 20
  # The second frame starts from the first pose (no velocity yet) and the room's camera moves ~3 cm a
  # frame: the paper's 0.0005 cannot reach that in 20 steps.
  lr_rotation: 0.001
  lr_translation: 0.002
mapping:
  iterations: 20
  every: 1
  lr:
    # Pixels are ~2.5 cm at 3 m here (vs ~5 mm on Replica), so positions need 10x SplaTAM's step.
    means: 0.001
  final_iterations: 150
keyframes:
  every: 4
  window_size: 8
run:
  eval_stride: 5
semantics:
  # The paper's semantic path on the room's GT labels, with simulated DINOv2-like features (a
  # simulation: the real model needs local weights, docs/semantics.md) and the sensor's relative depth.
  enabled: true
  head: gt
  features: sim
  spatial: sensor
