#!/usr/bin/env bash
# One GPU visit for issue 20: the redkitchen-dev frames at 640 x 480 with the TUM preset (its own 200
# tracking and 30 mapping iterations, every frame of the 250), with the colour registered to the depth
# camera (calibrate-color's estimate, docs/datasets.md), then the same with colour as it is. Prints the
# metrics lines; outputs go to $OUT.
# Carry the frames as .dev/redkitchen-dev (cp -r ../shared/data/redkitchen-dev .dev/; about 30 MB) with
# .dev/warp_on_device.sh, and run after `source .dev/warp_on_device.sh`.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
DATA=${DATA:-.dev/redkitchen-dev}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
printf 'base: tum\nrun:\n  progress: false\n' > /tmp/rk_tum.yaml
printf 'base: tum\ndataset:\n  color_camera: {fx: 526.5, fy: 522.84, cx: 319.55, cy: 240.0, translation_m: [-0.0226, 0.0, 0.0]}\nrun:\n  progress: false\n' > /tmp/rk_tum_registered.yaml
for name in tum_registered tum; do
  echo "=== $name $(date +%T)"
  timeout 285 python -m neds_slam.cli run --data "$DATA" --config /tmp/rk_$name.yaml --out "$OUT/rk_$name" \
    --device cuda --no-progress > "$OUT/rk_$name.log" 2>&1
  rc=$?
  grep -E "ate_rmse|ate_splatam|psnr|depth_l1|tracking_ms|mapping_ms|fps|gpu_peak|diverge|recovered|skipped" "$OUT/rk_$name.log"
  [ $rc -eq 0 ] || { echo "exit $rc; the log's end:"; tail -15 "$OUT/rk_$name.log"; }
  rm -f "$OUT/rk_$name/map.pt"
done
