# Issue 18's stand-in on this 2-core machine: four small runs (Base and VCVP_w10 C on two seeds of the
# room) as a sweep, one run at a time against two at once (local workers, and Ray tasks of one CPU each).
# `bash benchmarks/ray_scaling.sh benchmarks/sweeps/ray_scaling_cpu.yaml` runs all three and times them.
description: "Sweep scaling on CPU workers: Base and VCVP_w10 C, two seeds of the room at 120 x 90"
datasets:
  - name: room_seed0
    synthetic: {frames: 20, width: 120, height: 90, seed: 0}
  - name: room_seed1
    synthetic: {frames: 20, width: 120, height: 90, seed: 1}
overrides:
  semantics.enabled: false
  keyframes.window_size: 12
configs:
  - name: Base
    config: synthetic
  - name: VCVP_w10 C
    config: synthetic
    overrides:
      pruning.views: {method: vcvp, keyframes: 10, virtual_views: C}
