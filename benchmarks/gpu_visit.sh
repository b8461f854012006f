#!/usr/bin/env bash
# One GPU visit: CUDA tests of wsplat, the render benchmark (all compositing variants at 1M first, then
# every size), a kernel profile; prints the tables last. Run on the device machine after
# `source .dev/warp_on_device.sh` (see DEVELOPERS.md). STAGES picks parts: tests,variants,profile,full.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
STAGES=${STAGES:-tests,variants,profile,full}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.sm --format=csv,noheader
python -c "import torch, warp; print('torch', torch.__version__, 'warp', warp.__version__)"
has() { [[ ",$STAGES," == *",$1,"* ]]; }
if has tests; then
  if python -m pytest --version >/dev/null 2>&1; then
    WSPLAT_COMPOSITE=warp timeout 300 python -m pytest tests/wsplat -q -x -k "cuda" -p no:cacheprovider 2>&1 | tee "$OUT/pytest_cuda.log" | tail -15
  else
    echo "pytest missing on this machine"
  fi
fi
if has variants; then
  python benchmarks/render.py --sizes 1000000 --variants simple,batched,warp --repeats 20 2>&1 | tee "$OUT/variants.txt"
fi
if has profile; then
  WSPLAT_COMPOSITE=${VARIANT:-warp} python benchmarks/render.py --profile --sizes 1000000 2>&1 | tee "$OUT/profile.txt" | head -32
fi
if has full; then
  WSPLAT_COMPOSITE=${VARIANT:-warp} python benchmarks/render.py --json "$OUT/render.json" 2>&1 | tee "$OUT/render.txt"
fi
