#!/usr/bin/env bash
# One GPU visit: CUDA tests of wsplat, the compositing variants, the host-side cost and a timeline of one
# render, the full render benchmark, the SLAM iteration benchmark and (if its scene was carried) a SLAM run.
# Prints short tables; full outputs go to $OUT. Run on the device machine after
# `source .dev/warp_on_device.sh` (see DEVELOPERS.md). STAGES picks parts (comma-separated):
# quicktests,fusedtests,tests,variants,wideforward,host,timeline,full,profile,ncu,slamiter,slam.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
STAGES=${STAGES:-tests,variants,wideforward,host,timeline,full,slamiter}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.sm --format=csv,noheader | tee "$OUT/gpu.txt"
python -c "import torch, warp; print('torch', torch.__version__, 'warp', warp.__version__)" | tee -a "$OUT/gpu.txt"
git log -1 --format="device clone HEAD %h (the carried working tree may be newer: name its commit in the notes)" 2>/dev/null | tee -a "$OUT/gpu.txt"
has() { [[ ",$STAGES," == *",$1,"* ]]; }
stage() { echo "=== $1 $(date +%T)"; }
if has quicktests; then
  stage quicktests
  timeout 300 python -m pytest tests/wsplat -q -x -p no:cacheprovider \
    -k "cuda and (every_variant or variants_agree or geometry_only or forms_match or left_out or freed or test_gradients_match_dense)" 2>&1 | tee "$OUT/pytest_quick.log" | tail -3
fi
if has fusedtests; then
  stage fusedtests
  timeout 300 python -m pytest tests/wsplat/test_launcher.py tests/neds_slam/test_fused.py tests/neds_slam/test_tracking.py \
    tests/neds_slam/test_gaussian_map.py -q -x -p no:cacheprovider -k "cuda" 2>&1 | tee "$OUT/pytest_fused.log" | tail -3
fi
if has tests; then
  stage tests
  timeout 420 python -m pytest tests/wsplat -q -x -k "cuda" -p no:cacheprovider 2>&1 | tee "$OUT/pytest_cuda.log" | tail -4
fi
if has variants; then
  stage variants
  python benchmarks/render.py --sizes "${SIZES:-1000000,3000000}" --variants "${VARIANTS:-simple,warp}" \
    --repeats 20 --json "$OUT/variants.json" 2>&1 | tee "$OUT/variants.txt" | tail -19
fi
if has wideforward; then
  stage "wideforward (batched forward for 6 channels too)"
  python benchmarks/render.py --sizes 1000000,3000000 --batched-forward-channels 8 --repeats 20 2>&1 | tee "$OUT/wideforward.txt" | tail -5
fi
if has host; then
  stage host
  python benchmarks/render.py --host > "$OUT/host.txt" 2>&1; head -3 "$OUT/host.txt"
fi
if has timeline; then
  stage timeline
  python benchmarks/render.py --timeline --sizes 1000000 2>&1 | tee "$OUT/timeline.txt" | tail -30
fi
if has full; then
  stage full
  python benchmarks/render.py --json "$OUT/render.json" 2>&1 | tee "$OUT/render.txt" | tail -8
fi
if has profile; then
  stage profile
  for n in 1000000 3000000; do
    python benchmarks/render.py --profile --sizes $n 2>&1 | tee "$OUT/profile_$n.txt" | grep -E "Self CUDA total|composite|project|emit|gather|cub|find_tile" | cut -c1-60,100-125
  done
fi
if has ncu; then
  stage "ncu (compositing and projection-backward kernels, second of three iterations, N = ${NCU_N:-3000000})"
  timeout 300 ncu --clock-control none -k regex:"composite|project_gaussians_backward" --launch-skip 3 --launch-count 3 \
    --section SpeedOfLight --section Occupancy --section LaunchStats --section WarpStateStats \
    --section SchedulerStats --section InstructionStats --section MemoryWorkloadAnalysis \
    python benchmarks/render.py --ncu-run --sizes "${NCU_N:-3000000}" > "$OUT/ncu.txt" 2>&1
  grep -E "composite_|project_gaussians_b|Duration|Compute \(SM\) Throughput|Memory Throughput|Registers Per|Achieved Occupancy|Issue Slots Busy|No Eligible|Warp Cycles Per Issued|Executed Ipc Active|Shared Memory Configuration Size|Theoretical Occupancy" "$OUT/ncu.txt" | cut -c1-110 | head -40
fi
if has slamiter; then
  stage slamiter
  timeout 300 python benchmarks/slam_iteration.py 2>&1 | tee "$OUT/slam_iteration.txt" | tail -6
fi
if has slam; then
  stage slam
  # The SLAM at Replica's resolution on the synthetic room, written here (~35 s on 16 cores) unless carried
  # as data/synth_1200x680; then the map's compositing work per pixel against the room scene's.
  data=data/synth_1200x680
  if [ ! -d "$data" ]; then
    data=/tmp/synth_1200x680
    [ -d "$data" ] || timeout 200 python -m neds_slam.cli synth "$data" --frames 20 --width 1200 --height 680 | tail -1
  fi
  timeout 300 python -m neds_slam.cli run --data "$data" --config replica --out "$OUT/slam" --device cuda --no-progress 2>&1 | tail -22
  echo "--- per frame (timings.csv), first 6 and last 2 frames"; head -7 "$OUT/slam/timings.csv"; tail -2 "$OUT/slam/timings.csv"
  python -c "import json; m = json.load(open('$OUT/slam/metrics.json')); print('warmup_seconds', m['warmup_seconds'], 'gpu_memory', m['gpu_memory'])"
  timeout 120 python benchmarks/map_stats.py "$OUT/slam" 2>&1 | tee "$OUT/map_stats.txt" | tail -4
  rm -f "$OUT/slam/map.pt" "$OUT/slam"/*.ckpt 2>/dev/null  # too large to come back
  if [ -n "${SLAM_NO_WARMUP:-}" ]; then  # the same run without the warm-up: what the one-off costs did to the means
    printf 'base: replica\nrun:\n  warmup: false\n' > /tmp/replica_no_warmup.yaml
    timeout 300 python -m neds_slam.cli run --data "$data" --config /tmp/replica_no_warmup.yaml --out "$OUT/slam_no_warmup" \
      --device cuda --no-progress 2>&1 | grep -E "tracking_ms|mapping_ms|fps"
    head -4 "$OUT/slam_no_warmup/timings.csv"
    rm -f "$OUT/slam_no_warmup/map.pt" 2>/dev/null
  fi
fi
stage done
