#!/usr/bin/env bash
# One GPU visit: CUDA tests of wsplat, the render benchmark (all compositing variants at 1M first, then
# every size), a kernel profile; prints the tables last. Run on the device machine after
# `source .dev/warp_on_device.sh` (see DEVELOPERS.md). STAGES picks parts: tests,variants,profile,full.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
STAGES=${STAGES:-tests,variants,profile,full,slam}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.sm --format=csv,noheader
python -c "import torch, warp; print('torch', torch.__version__, 'warp', warp.__version__)"
has() { [[ ",$STAGES," == *",$1,"* ]]; }
if has tests; then
  if python -m pytest --version >/dev/null 2>&1; then
    WSPLAT_COMPOSITE=${VARIANT:-warp} timeout 300 python -m pytest tests/wsplat -q -k "cuda" -p no:cacheprovider 2>&1 | tee "$OUT/pytest_cuda.log" | tail -15
  else
    echo "pytest missing on this machine"
  fi
fi
if has variants; then
  python benchmarks/render.py --sizes 1000000 --variants simple,warp --repeats 20 2>&1 | tee "$OUT/variants.txt"
fi
if has profile; then
  for n in 1000000 3000000; do
    WSPLAT_COMPOSITE=${VARIANT:-warp} python benchmarks/render.py --profile --sizes $n 2>&1 | tee "$OUT/profile_$n.txt" | grep -E "Self CUDA total|composite|project|emit|gather|cub|find_tile" | cut -c1-60,100-125
  done
fi
if has full; then
  WSPLAT_COMPOSITE=${VARIANT:-warp} python benchmarks/render.py --json "$OUT/render.json" 2>&1 | tee "$OUT/render.txt"
fi
if has slam; then
  # The SLAM at Replica's resolution: a synthetic scene written on the CPU machine (carried as
  # data/synth_1200x680: neds-slam synth data/synth_1200x680 --frames 20 --width 1200 --height 680).
  if [ -d data/synth_1200x680 ]; then
    WSPLAT_COMPOSITE=${VARIANT:-warp} timeout 400 python -m neds_slam.cli run --data data/synth_1200x680 --config replica \
      --out "$OUT/slam" --device cuda --no-progress 2>&1 | tail -25
    python -c "import json; m = json.load(open('$OUT/slam/metrics.json')); print({k: m.get(k) for k in ('tracking_ms_per_iter', 'mapping_ms_per_iter', 'fps', 'ate_rmse_cm', 'psnr', 'depth_l1_cm', 'num_gaussians', 'frames')})"
  else
    echo "no data/synth_1200x680 carried: SLAM timing skipped"
  fi
fi
