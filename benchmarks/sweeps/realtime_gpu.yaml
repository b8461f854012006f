# Issue 16 on one GPU: the sequential mode against the real-time one (run.concurrent) and tracking's
# early exit (tracking.converge_window), on the synthetic room at Replica's resolution with the Replica
# preset (60 tracking / 40 mapping iterations), and two rows with semantics on (GT head, simulated
# features). `STAGES=race,realtime bash benchmarks/gpu_visit.sh` runs it; so does
# `neds-slam sweep benchmarks/sweeps/realtime_gpu.yaml --out DIR` on any CUDA machine.
description: "Real time on one GPU: sequential, concurrent, early exit (synthetic room, 1200 x 680, Replica preset)"
datasets:
  - name: room_1200x680
    synthetic: {frames: 40, width: 1200, height: 680, seed: 0}
overrides:
  semantics.enabled: false
configs:
  - name: sequential
    config: replica
  - name: realtime
    config: replica
    overrides: {run.concurrent: true}
  - name: sequential early exit
    config: replica
    overrides: {tracking.converge_window: 10}
  - name: realtime early exit
    config: replica
    overrides: {run.concurrent: true, tracking.converge_window: 10}
  - name: sequential semantics
    config: replica
    overrides: {semantics: {enabled: true, head: gt, features: sim, spatial: sensor}}
  - name: realtime early exit semantics
    config: replica
    overrides: {run.concurrent: true, tracking.converge_window: 10, semantics: {enabled: true, head: gt, features: sim, spatial: sensor}}
