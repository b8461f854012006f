"""The shared benchmark toolkit, imported by the scripts of benchmarks/ (their folder is on sys.path):

- `timing`: the one timing helper (CUDA events on a CUDA device, perf_counter on the CPU; warm-up,
  repeats, median and spread);
- `scenes`: the one scene builder (the room of Gaussians, Replica's camera, a render case, small poses);
- `results`: the one results schema (wsplat-bench/1), its writer, reader and validator;
- `recording`: the `--record PATH` option that writes a script's printed rows as a record;
- `visit_header.sh`: the header the visit scripts source (gpu_visit.sh, ray_scaling.sh).
"""
