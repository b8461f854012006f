#!/usr/bin/env bash
# One GPU visit for issue 16: the concurrency tests on CUDA (two threads rendering at once; the concurrent
# SLAM mode), then the sweep benchmarks/sweeps/realtime_gpu.yaml (sequential against --realtime, with and
# without tracking's early exit) and its summary table. Run after `source .dev/warp_on_device.sh`.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
echo "=== concurrency tests on CUDA $(date +%T)"
timeout 400 python -m pytest tests/wsplat/test_concurrency.py tests/neds_slam/test_concurrent.py -q -x -p no:cacheprovider \
  2>&1 | tee "$OUT/pytest_concurrency.log" | tail -4
echo "=== sweep $(date +%T)"
timeout 900 python -m neds_slam.cli sweep benchmarks/sweeps/realtime_gpu.yaml --out /tmp/realtime_sweep --no-progress \
  2>&1 | tee "$OUT/sweep.log" | grep -E "done|failed|runs to do"
cp /tmp/realtime_sweep/summary.* "$OUT/" 2>/dev/null
sed -n '/Mean over datasets/,/^A mean/p' /tmp/realtime_sweep/summary.md
