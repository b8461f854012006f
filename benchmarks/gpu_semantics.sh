#!/usr/bin/env bash
# One GPU visit for the semantic path (issue 12): CUDA tests of the semantics and the map, a SLAM run of
# the synthetic room at 1200 x 680 with semantics off and on (GT head, simulated features), the SCFF
# ablation rows at that size (noisy head), and the 2D networks' timings. Prints short tables; full
# outputs go to $OUT. Run on the device after `source .dev/warp_on_device.sh`; carry .dev/wheels (the
# transformers wheels, `pip download` for Python 3.12) for the DINOv2 / Depth Anything rows.
# STAGES picks parts: tests,slam,vcvp,ablate,bench (vcvp: the room with VCVP w10 C, semantics off, to
# compare with slam's nosem run).
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
STAGES=${STAGES:-tests,slam,ablate,bench}
FRAMES=${FRAMES:-20}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.sm --format=csv,noheader | tee "$OUT/gpu.txt"
has() { [[ ",$STAGES," == *",$1,"* ]]; }
stage() { echo "=== $1 $(date +%T)"; }
if [ -d .dev/wheels ] && ! python -c "import transformers" 2>/dev/null; then
  # Only the distributions this machine lacks, without dependency resolution (the carried set is cut to
  # what importing the models needs, to fit beside warp's second part in one call).
  for wheel in .dev/wheels/*.whl; do
    dist=$(basename "$wheel" | cut -d- -f1)
    pip show -q "$dist" > /dev/null 2>&1 || pip install -q --no-deps --no-index "$wheel" >> "$OUT/pip.txt" 2>&1
  done
fi
python -c "import torch, warp; print('torch', torch.__version__, 'warp', warp.__version__)" | tee -a "$OUT/gpu.txt"
python -c "import transformers; print('transformers', transformers.__version__)" 2>/dev/null | tee -a "$OUT/gpu.txt"
data=/tmp/synth_1200x680
if has slam || has ablate || has vcvp; then
  [ -f "$data/semantic_sim.json" ] || timeout 240 python -m neds_slam.cli synth "$data" --frames "$FRAMES" --width 1200 --height 680 | tail -1
  printf 'base: replica\nsemantics:\n  enabled: true\n  head: gt\n  features: sim\n  spatial: sensor\n' > /tmp/replica_sem.yaml
  printf 'base: replica\nsemantics:\n  enabled: false\n' > /tmp/replica_nosem.yaml
  printf 'base: replica\nsemantics:\n  enabled: false\npruning:\n  views:\n    method: vcvp\n    keyframes: 10\n    virtual_views: C\n' > /tmp/replica_vcvp.yaml
fi
if has tests; then
  stage tests
  timeout 400 python -m pytest tests/neds_slam/semantics tests/neds_slam/test_gaussian_map.py tests/neds_slam/test_mapping.py \
    tests/neds_slam/view_pruning tests/wsplat/test_visibility.py \
    -q -x -p no:cacheprovider -k "cuda or device" 2>&1 | tee "$OUT/pytest_semantics.log" | tail -3
fi
names=""
has slam && names="nosem sem"
has vcvp && names="$names vcvp"
if [ -n "$names" ]; then
  for name in $names; do
    stage "slam $name"
    timeout 300 python -m neds_slam.cli run --data "$data" --config /tmp/replica_$name.yaml --out "$OUT/slam_$name" \
      --device cuda --no-progress 2>&1 | grep -E "ate_rmse|psnr|depth_l1|miou|tracking_ms|mapping_ms|fps|map_mb|gpu_peak"
    python -c "import json; m = json.load(open('$OUT/slam_$name/metrics.json')); print({k: m.get(k) for k in ('warmup_seconds', 'loop_seconds', 'semantic_2d_ms_per_frame', 'scff_ms_per_keyframe', 'semantic_seconds', 'miou_per_class', 'view_check_ms_per_keyframe', 'view_outliers', 'view_checks')})"
    rm -f "$OUT/slam_$name/map.pt" "$OUT/slam_$name/renders.png"
  done
fi
if has ablate; then
  stage "ablate scff (noisy head, simulated features) at 1200x680"
  printf 'base: replica\nsemantics:\n  enabled: true\n' > /tmp/replica_ablate.yaml
  timeout 500 python -m neds_slam.cli ablate scff --data "$data" --config /tmp/replica_ablate.yaml --out "$OUT/ablate" \
    --device cuda 2>&1 | grep -E "^\|"
  rm -f "$OUT"/ablate/*/map.pt "$OUT"/ablate/*/renders.png
fi
if has bench; then
  stage bench
  timeout 300 python benchmarks/semantics_2d.py --device cuda 2>&1 | tee "$OUT/semantics_2d.txt" | tail -7
fi
if has vcvp; then
  stage "view pruning cost"
  timeout 200 python benchmarks/view_pruning.py --device cuda --json "$OUT/view_pruning.json" 2>&1 | tail -5
fi
stage done
