#!/usr/bin/env bash
# One GPU visit for the real-data rows (issues 20 and 31): the redkitchen-dev frames at 640 x 480 with the
# TUM preset (200 tracking and 30 mapping iterations), the colour registered to the depth camera
# (calibrate-color's estimate, docs/datasets.md) unless a run says otherwise. Prints the metrics lines and
# a tar of each run folder (less its map) goes to $OUT.
#
# RUNS picks rows of the table below by name (default: registered plain); each row is
#   name | frames (run's --frames) | downscale | YAML lines added to the run's config (';'-separated).
# The frames (29 MB) and warp's second part (39 MB) exceed one call's 64 MiB, so they go in two parts:
#   mkdir -p .dev/rk1 .dev/rk2 && cp -r ../shared/data/redkitchen-dev/depth .dev/rk1/ &&
#   cp -r ../shared/data/redkitchen-dev/{rgb,camera.yaml,groundtruth.txt,README.md} .dev/rk2/
# call 1 carries .dev/warp_gpu.part00 and .dev/rk1: mkdir -p /tmp/wparts /tmp/rk && cp .dev/warp_gpu.part00
#   /tmp/wparts/ && cp -r .dev/rk1/* /tmp/rk/
# call 2 carries .dev/warp_gpu.part01, .dev/warp_on_device.sh and .dev/rk2: source .dev/warp_on_device.sh &&
#   cp -r .dev/rk2/* /tmp/rk/ && RUNS="registered icp" DATA=/tmp/rk bash benchmarks/gpu_real_data.sh
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
DATA=${DATA:-/tmp/rk}
LIMIT=${LIMIT:-290}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
REGISTERED='dataset:;  color_camera: {fx: 526.5, fy: 522.84, cx: 319.55, cy: 240.0, translation_m: [-0.0226, 0.0, 0.0]}'
ICP='tracking:;  icp: {levels: 3}'
declare -A TABLE=(
  [plain]="::1|1|"
  [registered]="::1|1|$REGISTERED"
  [icp]="::1|1|$REGISTERED;$ICP"
  [icp_60]="::1|1|$REGISTERED;$ICP;  iterations: 60"
  [registered_60]="::1|1|$REGISTERED;tracking:;  iterations: 60"
  [icp_stride2]="::2|1|$REGISTERED;$ICP"
  [icp_stride4]="::4|1|$REGISTERED;$ICP"
  [registered_stride2]="::2|1|$REGISTERED"
  [registered_stride4]="::4|1|$REGISTERED"
  [icp_320_stride2]="::2|2|$REGISTERED;$ICP;  iterations: 40;mapping:;  iterations: 30"
  [icp_320_stride4]="::4|2|$REGISTERED;$ICP;  iterations: 40;mapping:;  iterations: 30"
  [registered_320_stride2]="::2|2|$REGISTERED;tracking:;  iterations: 40;mapping:;  iterations: 30"
  [registered_320_stride4]="::4|2|$REGISTERED;tracking:;  iterations: 40;mapping:;  iterations: 30"
  [registered_60_exposure]="::1|1|$REGISTERED;tracking:;  iterations: 60;  exposure_compensation: true"
  [registered_60_noise]="::1|1|$REGISTERED;tracking:;  iterations: 60;  depth_noise_weighting: true"
  [icp_vcvp]="::1|1|$REGISTERED;$ICP;pruning:;  views: {method: vcvp}"
  [registered_vcvp]="::1|1|$REGISTERED;pruning:;  views: {method: vcvp}"
)
for name in ${RUNS:-registered plain}; do
  row=${TABLE[$name]:-}
  [ -n "$row" ] || { echo "no run named $name (known: ${!TABLE[*]})"; continue; }
  IFS='|' read -r frames downscale extra <<< "$row"
  config=/tmp/rk_$name.yaml
  { echo "base: tum"; echo "run:"; echo "  progress: false"; echo "$extra" | tr ';' '\n'; } > "$config"
  echo "=== $name (frames $frames, downscale $downscale) $(date +%T)"
  timeout "$LIMIT" python -m neds_slam.cli run --data "$DATA" --config "$config" --out "$OUT/rk_$name" \
    --frames "$frames" --downscale "$downscale" --device cuda --no-progress > "$OUT/rk_$name.log" 2>&1
  rc=$?
  grep -E "ate_rmse|ate_splatam|psnr|depth_l1|tracking_ms|mapping_ms|fps|gpu_peak|gaussians|diverge|recovered|skipped" "$OUT/rk_$name.log"
  [ $rc -eq 0 ] || { echo "exit $rc; the log's end:"; tail -15 "$OUT/rk_$name.log"; }
  rm -f "$OUT/rk_$name/map.pt" "$OUT/rk_$name"/checkpoint*
  tar czf "$OUT/rk_$name.tgz" -C "$OUT" "rk_$name" && rm -rf "$OUT/rk_$name"
done
