#!/usr/bin/env bash
# One GPU visit of diagnosis for issues 27 and 28, in stages (STAGES=race,slam,sem; default all):
#   race: the CUDA concurrency tests on this tree, the same tests on the tree before the fix (.dev/old_tree,
#         `git archive efc50ec wsplat neds_slam pyproject.toml`, when carried), and the two-thread render
#         test under compute-sanitizer memcheck and racecheck;
#   slam: the synthetic room at 1200 x 680 (20 frames, Replica preset, semantics off) sequential and
#         concurrent; a concurrent run of a small room under memcheck;
#   sem:  benchmarks/semantic_profile.py at 1200 x 680, then a sweep of the suspects of issue 27 (GT head,
#         simulated features) and benchmarks/semantic_codes.py on each run.
# Run after `source .dev/warp_on_device.sh`. Full outputs under $OUT.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
STAGES=${STAGES:-race,slam,sem}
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
  for tool in memcheck racecheck; do
    stage "compute-sanitizer $tool: two threads rendering at once"
    timeout 240 compute-sanitizer --tool $tool --print-limit 20 python -m pytest tests/wsplat/test_concurrency.py -q \
      -p no:cacheprovider -k "cuda and two_threads_rendering" > "$OUT/sanitizer_$tool.log" 2>&1
    echo "exit $?"; grep -E "ERROR SUMMARY|RACECHECK SUMMARY|passed|failed" "$OUT/sanitizer_$tool.log" | tail -3
  done
fi
if has slam; then
  wait_for_data
  printf 'base: replica\nsemantics:\n  enabled: false\n' > /tmp/nosem.yaml
  printf 'base: replica\nsemantics:\n  enabled: false\nrun:\n  concurrent: true\n' > /tmp/rt.yaml
  for name in nosem rt; do
    stage "slam $name 1200x680"
    timeout 200 python -m neds_slam.cli run --data "$data" --config /tmp/$name.yaml --out /tmp/slam_$name --overwrite \
      --device cuda --no-progress > "$OUT/slam_$name.log" 2>&1
    echo "exit $?"; grep -E "ate_rmse|psnr |tracking_ms|mapping_ms|fps|Error|error" "$OUT/slam_$name.log" | head -8
  done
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
  stage "issue 27 suspects sweep (GT head, simulated features)"
  cat > /tmp/suspects.yaml <<EOS
description: "Issue 27 suspects: synthetic room 1200 x 680, 20 frames, Replica preset, GT head, simulated features"
datasets:
  - name: room
    path: $data
overrides:
  semantics: {enabled: true, head: gt, features: sim, spatial: sensor}
configs:
  - {name: default, config: replica}
  - {name: 32-d, config: replica, overrides: {semantics.encoder: false}}
  - {name: penalty 0, config: replica, overrides: {semantics.code_penalty: 0.0}}
  - {name: penalty 0.1, config: replica, overrides: {semantics.code_penalty: 0.1}}
  - {name: map lr x10, config: replica, overrides: {mapping.lr.features: 0.05}}
  - {name: decoder frozen in mapping, config: replica, overrides: {semantics.decoder_lr: 0.0}}
  - {name: scff 200, config: replica, overrides: {semantics.scff_iterations: 200}}
  - {name: unbalanced, config: replica, overrides: {semantics.balanced_classes: false}}
  - {name: no smoothing, config: replica, overrides: {semantics.label_smoothing: 0.0}}
  - {name: crop 384, config: replica, overrides: {semantics.scff_crop_px: 384}}
  - {name: lambda x10, config: replica, overrides: {semantics.loss_weight: 0.5}}
EOS
  timeout 420 python -m neds_slam.cli sweep /tmp/suspects.yaml --out /tmp/suspects --workers 3 --no-progress \
    > "$OUT/suspects_sweep.log" 2>&1
  echo "exit $?"
  python benchmarks/semantic_codes.py /tmp/suspects/*/room > "$OUT/suspects_codes.md" 2>&1
  python - <<'EOS'
import json, glob
for path in sorted(glob.glob("/tmp/suspects/*/room/metrics.json")):
    m = json.load(open(path)); pc = m.get("miou_per_class") or {}; p2 = m.get("miou_2d_per_class") or {}
    low = {k: round(v, 3) for k, v in pc.items() if v < 0.9}
    print(f"{path.split('/')[3]:<28} miou {m.get('miou', 0):.3f} 2d {m.get('miou_2d') or 0:.3f} mapping {m.get('mapping_ms_per_iter', 0):.2f} "
          f"ate {m.get('ate_rmse_cm', 0):.3f} low {low} 2d-low {({k: round(v, 3) for k, v in p2.items() if v < 0.9})}")
EOS
  cp /tmp/suspects/summary.md "$OUT/" 2>/dev/null
fi
stage done
