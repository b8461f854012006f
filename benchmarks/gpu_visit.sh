#!/usr/bin/env bash
# One GPU visit: CUDA tests of wsplat, the render benchmark, a kernel profile; prints a short table last.
# Run on the device machine after `source .dev/warp_on_device.sh` (see DEVELOPERS.md).
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
python -c "import torch, warp; print('torch', torch.__version__, 'warp', warp.__version__)"
if python -m pytest --version >/dev/null 2>&1; then
  python -m pytest tests/wsplat -q -k "cuda" -p no:cacheprovider 2>&1 | tee "$OUT/pytest_cuda.log" | tail -15
else
  echo "pytest missing on this machine"
fi
if [ "${PROFILE:-1}" = 1 ]; then
  python benchmarks/render.py --profile --sizes 1000000 2>&1 | tee "$OUT/profile.txt" | head -40
fi
python benchmarks/render.py --json "$OUT/render.json" 2>&1 | tee "$OUT/render.txt"
