#!/usr/bin/env bash
# One GPU visit of diagnosis for issues 27 and 28, in stages (STAGES=race,slam,sem; default all):
#   race: the CUDA concurrency tests on this tree, and the same tests on the tree before the fix
#         (.dev/old_tree, `git archive efc50ec wsplat neds_slam pyproject.toml`, when carried);
#   slam: the synthetic room at 1200 x 680 (20 frames, Replica preset) sequential and concurrent, with and
#         without tracking's early exit, semantics off; and sequential with semantics on (GT head);
#   sanitize: the two-thread render test under compute-sanitizer memcheck and racecheck, and a concurrent
#         run of a small room under memcheck;
#   sem:  benchmarks/semantic_profile.py at 1200 x 680, then a sweep of issue 27's rows (the default code book
#         with its L1 and per-Gaussian readout against efc50ec's MLP, 32-d and Base_S; GT, noisy and cell heads) and benchmarks/semantic_codes.py on each run.
# Run after `source .dev/warp_on_device.sh`. Full outputs under $OUT.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
STAGES=${STAGES:-race,slam,sanitize,sem}
mkdir -p "$OUT"
has() { [[ ",$STAGES," == *",$1,"* ]]; }
stage() { echo "=== $1 $(date +%T)"; }
data=/tmp/synth_1200x680
small=/tmp/synth_160x120
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee -a "$OUT/gpu.txt"
git log -1 --format=%h 2>/dev/null | tee -a "$OUT/gpu.txt"
# The room is made once per machine, in the background (its own session, so it outlives this call).
if [ ! -e /tmp/synth.started ]; then
  touch /tmp/synth.started
  setsid nohup bash -c "python -m neds_slam.cli synth $small --frames 8 --width 160 --height 120 > /tmp/synth_small.log 2>&1; \
    python -m neds_slam.cli synth $data --frames 20 --width 1200 --height 680 > /tmp/synth.log 2>&1; touch /tmp/synth.done" \
    > /dev/null 2>&1 < /dev/null &
fi
wait_for_data() { for _ in $(seq 1 300); do [ -e /tmp/synth.done ] && return 0; sleep 1; done; echo "synth not done"; cat /tmp/synth.log; }
if has race; then
  stage "concurrency tests on CUDA, this tree"
  timeout 300 python -m pytest tests/wsplat/test_concurrency.py tests/neds_slam/test_concurrent.py -q -p no:cacheprovider -k cuda \
    2>&1 | tee "$OUT/pytest_concurrency.log" | tail -4
  if [ -d .dev/old_tree/wsplat ]; then
    stage "the same tests on the tree before the fix (efc50ec)"
    rm -rf .dev/old_tree/tests && cp -r tests .dev/old_tree/
    (cd .dev/old_tree && timeout 200 python -m pytest tests/wsplat/test_concurrency.py -q -p no:cacheprovider -k cuda \
      2>&1 | tee "$OUT/pytest_concurrency_old.log" | grep -E "passed|failed|^FAILED|Error" | head -8)
  fi
fi
if has slam; then
  wait_for_data
  printf 'base: replica\nsemantics:\n  enabled: false\n' > /tmp/nosem.yaml
  printf 'base: replica\nsemantics:\n  enabled: false\nrun:\n  concurrent: true\n' > /tmp/rt.yaml
  printf 'base: replica\nsemantics:\n  enabled: true\n  head: gt\n  features: sim\n  spatial: sensor\n' > /tmp/sem.yaml
  printf 'base: replica\nsemantics:\n  enabled: false\nrun:\n  concurrent: true\ntracking:\n  converge_window: 10\n' > /tmp/rt_exit.yaml
  for name in nosem rt rt_exit sem; do
    stage "slam $name 1200x680"
    timeout 200 python -m neds_slam.cli run --data "$data" --config /tmp/$name.yaml --out /tmp/slam_$name --overwrite \
      --device cuda --no-progress > "$OUT/slam_$name.log" 2>&1
    echo "exit $?"; grep -E "ate_rmse|psnr |miou |tracking_ms|mapping_ms|fps|Error|error" "$OUT/slam_$name.log" | head -9
    python -c "import json; m = json.load(open('/tmp/slam_$name/metrics.json')); print({k: m.get(k) for k in ('semantic_2d_ms_per_frame', 'scff_ms_per_keyframe', 'miou_per_class', 'gpu_peak_mb')})" 2>/dev/null
  done
fi
if has sanitize; then
  for tool in memcheck racecheck; do
    stage "compute-sanitizer $tool: two threads rendering at once"
    timeout 240 compute-sanitizer --tool $tool --print-limit 20 python -m pytest tests/wsplat/test_concurrency.py -q \
      -p no:cacheprovider -k "cuda and two_threads_rendering" > "$OUT/sanitizer_$tool.log" 2>&1
    echo "exit $?"; grep -E "ERROR SUMMARY|RACECHECK SUMMARY|passed|failed" "$OUT/sanitizer_$tool.log" | tail -3
  done
  wait_for_data
  stage "compute-sanitizer memcheck: concurrent SLAM, 160 x 120, 8 frames"
  printf 'base: synthetic\nsemantics:\n  enabled: false\nmapping:\n  final_iterations: 0\nrun:\n  concurrent: true\n  warmup: false\n' > /tmp/rt_small.yaml
  timeout 300 compute-sanitizer --tool memcheck --print-limit 20 python -m neds_slam.cli run --data "$small" --config /tmp/rt_small.yaml \
    --out /tmp/slam_rt_small --overwrite --device cuda --no-progress > "$OUT/sanitizer_slam.log" 2>&1
  echo "exit $?"; grep -E "ERROR SUMMARY|ate_rmse" "$OUT/sanitizer_slam.log" | tail -3
fi
if has sem; then
  wait_for_data
  stage "semantic path profile 1200x680"
  timeout 200 python benchmarks/semantic_profile.py "$data" --rows 30 > "$OUT/semantic_profile.txt" 2>&1
  head -12 "$OUT/semantic_profile.txt"
  stage "issue 27 sweep: decoders, heads, Table 6 rows (3 runs at once: mIoU only, not timings)"
  [ -d "$data/semantic_pred" ] || python benchmarks/make_pred_labels.py "$data" | tee "$OUT/pred_head.json"
  cat > /tmp/suspects.yaml <<EOS
description: "Issue 27: synthetic room 1200 x 680, 20 frames, Replica preset, simulated features and heads"
datasets:
  - name: room
    path: $data
overrides:
  semantics: {enabled: true, head: gt, features: sim, spatial: sensor}
configs:
  - {name: gt default (code book l1), config: replica}
  - {name: gt mlp ce as efc50ec, config: replica, overrides: {semantics.decoder: mlp, semantics.mapping_loss: cross_entropy, semantics.readout: rendered_code}}
  - {name: gt 32-d, config: replica, overrides: {semantics.encoder: false, semantics.decoder: mlp, semantics.mapping_loss: cross_entropy}}
  - {name: noisy Base_S, config: replica, overrides: {semantics.head: noisy, semantics.representation: label_colors}}
  - {name: noisy 32-d, config: replica, overrides: {semantics.head: noisy, semantics.encoder: false, semantics.decoder: mlp, semantics.mapping_loss: cross_entropy}}
  - {name: noisy default 3-d, config: replica, overrides: {semantics.head: noisy}}
  - {name: noisy mlp ce as efc50ec, config: replica, overrides: {semantics.head: noisy, semantics.decoder: mlp, semantics.mapping_loss: cross_entropy, semantics.readout: rendered_code}}
  - {name: pred cells default no features, config: replica, overrides: {semantics.head: pred, semantics.features: none}}
  - {name: pred cells Base_S, config: replica, overrides: {semantics.head: pred, semantics.representation: label_colors}}
EOS
  timeout 480 python -m neds_slam.cli sweep /tmp/suspects.yaml --out /tmp/suspects --workers 3 --no-progress \
    > "$OUT/suspects_sweep.log" 2>&1
  echo "exit $?"
  python benchmarks/semantic_codes.py /tmp/suspects/*/room > "$OUT/suspects_codes.md" 2>&1
  python - <<'EOS'
import json, glob
for path in sorted(glob.glob("/tmp/suspects/*/room/metrics.json")):
    m = json.load(open(path)); pc = m.get("miou_per_class") or {}
    low = {k: round(v, 2) for k, v in pc.items() if v < 0.9}
    print(f"{path.split('/')[3][:34]:<34} miou {m.get('miou') or 0:.3f} 2d {m.get('miou_2d') or 0:.3f} head {m.get('miou_head_per_frame') or 0:.3f} "
          f"MB {m.get('map_mb', 0):.1f} ate {m.get('ate_rmse_cm', 0):.3f} psnr {m.get('psnr', 0):.2f} low {low}")
EOS
  cp /tmp/suspects/summary.md "$OUT/" 2>/dev/null
fi
stage done
