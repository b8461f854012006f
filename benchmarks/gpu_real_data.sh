#!/usr/bin/env bash
# One GPU visit for issue 20: the redkitchen-dev frames at 640 x 480 with the TUM preset (its own 200
# tracking and 30 mapping iterations, every frame of the 250), with the colour registered to the depth
# camera (calibrate-color's estimate, docs/datasets.md), then the same with colour as it is. Prints the
# metrics lines; outputs go to $OUT.
# The frames (29 MB) and warp's second part (39 MB) exceed one call's 64 MiB, so they go in two parts:
#   mkdir -p .dev/rk1 .dev/rk2 && cp -r ../shared/data/redkitchen-dev/depth .dev/rk1/ &&
#   cp -r ../shared/data/redkitchen-dev/{rgb,camera.yaml,groundtruth.txt,README.md} .dev/rk2/
# call 1 carries .dev/warp_gpu.part00 and .dev/rk1: mkdir -p /tmp/wparts /tmp/rk && cp .dev/warp_gpu.part00
#   /tmp/wparts/ && cp -r .dev/rk1/* /tmp/rk/
# call 2 carries .dev/warp_gpu.part01, .dev/warp_on_device.sh and .dev/rk2: source .dev/warp_on_device.sh &&
#   cp -r .dev/rk2/* /tmp/rk/ && DATA=/tmp/rk bash benchmarks/gpu_real_data.sh
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
DATA=${DATA:-/tmp/rk}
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
