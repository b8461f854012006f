#!/usr/bin/env bash
# One GPU visit, in named stages: `STAGES=full,slamiter bash benchmarks/gpu_visit.sh`, or the stages as
# arguments (`bash benchmarks/gpu_visit.sh full slamiter`); `--list` prints them. Run on the device machine
# after `source .dev/warp_on_device.sh` (it assembles the carried Warp build). $OUT/gpu.txt says what ran
# it (card, driver, torch and warp, the tree); each stage writes its outputs under $OUT as it goes (a
# machine can be taken away mid-call), all the visit prints goes to $OUT/visit.log, and the benchmarks'
# results records to $OUT/records/<stage>/ (BENCH_TREE=<commit> names the commit a carried working tree
# is). Knobs, by stage: SIZES, VARIANTS (variants), NCU_N (ncu), SLAM_NO_WARMUP (slam), OLD, ROUNDS, SIZES
# (ab), FRAMES (the synthetic room at 1200 x 680, default 20), RUNS, ROWS_FILE, DATA, LIMIT (realdata).
STAGE_LIST=(
  "quicktests:the wsplat CUDA tests that catch most (variants, forms, geometry-only, freed buffers, gradients)"
  "fusedtests:the launcher's and the SLAM's fused-kernel CUDA tests (tracking, map)"
  "tests:every wsplat CUDA test"
  "variants:render.py over the compositing variants (SIZES, VARIANTS; default simple,culled)"
  "wideforward:render.py with the batched forward for up to 8 channels"
  "host:render.py --host: the host-side cost of a tiny render"
  "timeline:render.py --timeline at 1M: when each step of one render is issued and done"
  "full:render.py, the library default at 100k, 1M, 3M"
  "profile:render.py --profile: per-kernel CUDA times at 1M and 3M"
  "ncu:Nsight Compute on the compositing and projection-backward kernels (NCU_N, default 3M)"
  "slamiter:slam_iteration.py: one tracking and one mapping iteration at 1M, 1200 x 680"
  "slam:the SLAM on the synthetic room at 1200 x 680, then map_stats.py on its map (SLAM_NO_WARMUP=1 adds a run without warm-up)"
  "ab:render.py on this tree against an older one (OLD, default .dev/old_tree), alternating, ROUNDS rounds"
  "race:the concurrency tests on CUDA (two threads rendering; the concurrent SLAM), and on OLD when carried"
  "concurrent:the room at 1200 x 680 sequential and concurrent, with and without tracking's early exit, and with semantics"
  "sanitize:compute-sanitizer memcheck and racecheck on two threads rendering, memcheck on a concurrent small run"
  "realtime:the sweep benchmarks/sweeps/realtime_gpu.yaml (sequential against --realtime) and its summary"
  "semtests:the CUDA tests of the semantics, the map, mapping, view pruning and visibility"
  "semslam:the room at 1200 x 680 with semantics off and on (GT head, simulated features)"
  "vcvp:the room with VCVP (w10, C), semantics off, then view_pruning.py's cost per keyframe"
  "ablate:neds-slam ablate scff on the room (noisy head, simulated features)"
  "semantics2d:semantics_2d.py: the 2D networks (DINOv2, Depth Anything with carried .dev/wheels), SCFF, decoder"
  "semprofile:semantic_profile.py on the room: where the semantic path's time goes"
  "semsweep:issue 27's sweep of decoders and heads on the room, then semantic_codes.py on each run"
  "realdata:the redkitchen-dev frames at 640 x 480, TUM preset (RUNS picks rows, DATA the folder, LIMIT s a run)"
)
KNOWN=()
for entry in "${STAGE_LIST[@]}"; do KNOWN+=("${entry%%:*}"); done
if [ "${1:-}" = "--list" ]; then
  for entry in "${STAGE_LIST[@]}"; do printf '%-12s %s\n' "${entry%%:*}" "${entry#*:}"; done
  exit 0
fi
if [ $# -gt 0 ]; then STAGES=$(IFS=,; echo "$*"); fi
STAGES=${STAGES:-tests,variants,wideforward,host,timeline,full,slamiter}
source "$(dirname "$0")/toolkit/visit_header.sh"
check_stages "${KNOWN[@]}"
exec > >(tee -a "$OUT/visit.log") 2>&1  # all the visit prints, kept as it goes
write_header
records() { mkdir -p "$OUT/records/$1" && echo "$OUT/records/$1"; }  # where a stage's results records go

# The synthetic room at 1200 x 680 (data/synth_1200x680 when carried), and a small one at 160 x 120 for the
# sanitizer: written once per machine in the background (their own session, so they outlive this call)
# while the first stages run; wait_for_room blocks until both are there.
ROOM=data/synth_1200x680
[ -d "$ROOM" ] || ROOM=/tmp/synth_1200x680
SMALL_ROOM=/tmp/synth_160x120
if has slam || has concurrent || has sanitize || has semslam || has vcvp || has ablate || has semprofile || has semsweep; then
  if [ ! -e /tmp/synth.started ]; then
    touch /tmp/synth.started
    setsid nohup bash -c "python -m neds_slam.cli synth $SMALL_ROOM --frames 8 --width 160 --height 120 > /tmp/synth_small.log 2>&1; \
      [ -d $ROOM ] || python -m neds_slam.cli synth $ROOM --frames ${FRAMES:-20} --width 1200 --height 680 > /tmp/synth.log 2>&1; \
      touch /tmp/synth.done" > /dev/null 2>&1 < /dev/null &
  fi
fi
wait_for_room() { for _ in $(seq 1 300); do [ -e /tmp/synth.done ] && return 0; sleep 1; done; echo "synth not done"; cat /tmp/synth.log; }
# metrics KEYS...: the named keys of the last run's metrics.json ($1: the run folder).
metrics() { local run=$1; shift; python - "$run/metrics.json" "$@" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
print({k: m.get(k) for k in sys.argv[2:]})
PY
}

# ---- the renderer
if has quicktests; then
  stage quicktests
  timeout 300 python -m pytest tests/wsplat -q -x -p no:cacheprovider \
    -k "cuda and (every_variant or variants_agree or geometry_only or forms_match or left_out or freed or test_gradients_match_dense)" 2>&1 | tee "$OUT/pytest_quick.log" | tail -3
fi
if has fusedtests; then
  stage fusedtests
  timeout 300 python -m pytest tests/wsplat/test_launcher.py tests/neds_slam/slam/test_fused.py \
    tests/neds_slam/slam/front_end/test_tracking.py tests/neds_slam/slam/map/test_gaussian_map.py -q -x -p no:cacheprovider \
    -k "cuda" 2>&1 | tee "$OUT/pytest_fused.log" | tail -3
fi
if has tests; then
  stage tests
  timeout 420 python -m pytest tests/wsplat -q -x -k "cuda" -p no:cacheprovider 2>&1 | tee "$OUT/pytest_cuda.log" | tail -4
fi
if has variants; then
  stage variants
  python benchmarks/render.py --sizes "${SIZES:-1000000,3000000}" --variants "${VARIANTS:-simple,culled}" \
    --repeats 20 --json "$OUT/variants.json" --record "$(records variants)" 2>&1 | tee "$OUT/variants.txt" | tail -19
fi
if has wideforward; then
  stage "wideforward (batched forward for 6 channels too)"
  python benchmarks/render.py --sizes 1000000,3000000 --batched-forward-channels 8 --repeats 20 \
    --record "$(records wideforward)" 2>&1 | tee "$OUT/wideforward.txt" | tail -5
fi
if has host; then
  stage host
  python benchmarks/render.py --host --record "$(records host)" > "$OUT/host.txt" 2>&1; head -3 "$OUT/host.txt"
fi
if has timeline; then
  stage timeline
  python benchmarks/render.py --timeline --sizes 1000000 2>&1 | tee "$OUT/timeline.txt" | tail -30
fi
if has full; then
  stage full
  python benchmarks/render.py --json "$OUT/render.json" --record "$(records full)" 2>&1 | tee "$OUT/render.txt" | tail -8
fi
if has profile; then
  stage profile
  for n in 1000000 3000000; do
    python benchmarks/render.py --profile --sizes $n 2>&1 | tee "$OUT/profile_$n.txt" | grep -E "Self CUDA total|composite|project|emit|gather|cub|find_tile" | cut -c1-60,100-125
  done
fi
if has ncu; then
  stage "ncu (compositing and projection-backward kernels, second of three iterations, N = ${NCU_N:-3000000})"
  timeout 300 ncu --clock-control none -k regex:"composite|project_gaussians_backward" --launch-skip 3 --launch-count 3 \
    --section SpeedOfLight --section Occupancy --section LaunchStats --section WarpStateStats \
    --section SchedulerStats --section InstructionStats --section MemoryWorkloadAnalysis \
    python benchmarks/render.py --ncu-run --sizes "${NCU_N:-3000000}" > "$OUT/ncu.txt" 2>&1
  grep -E "composite_|project_gaussians_b|Duration|Compute \(SM\) Throughput|Memory Throughput|Registers Per|Achieved Occupancy|Issue Slots Busy|No Eligible|Warp Cycles Per Issued|Executed Ipc Active|Shared Memory Configuration Size|Theoretical Occupancy" "$OUT/ncu.txt" | cut -c1-110 | head -40
fi
if has slamiter; then
  stage slamiter
  timeout 300 python benchmarks/slam_iteration.py --record "$(records slamiter)" 2>&1 | tee "$OUT/slam_iteration.txt" | tail -6
fi
if has slam; then
  stage slam
  wait_for_room
  timeout 300 python -m neds_slam.cli run --data "$ROOM" --config replica --out "$OUT/slam" --device cuda --no-progress 2>&1 | tail -22
  echo "--- per frame (timings.csv), first 6 and last 2 frames"; head -7 "$OUT/slam/timings.csv"; tail -2 "$OUT/slam/timings.csv"
  metrics "$OUT/slam" warmup_seconds gpu_memory
  timeout 120 python benchmarks/map_stats.py "$OUT/slam" --record "$(records slam)" 2>&1 | tee "$OUT/map_stats.txt" | tail -4
  rm -f "$OUT/slam/map.pt" "$OUT/slam"/*.ckpt 2>/dev/null  # too large to come back
  if [ -n "${SLAM_NO_WARMUP:-}" ]; then  # the same run without the warm-up: what the one-off costs did to the means
    printf 'base: replica\nrun:\n  warmup: false\n' > /tmp/replica_no_warmup.yaml
    timeout 300 python -m neds_slam.cli run --data "$ROOM" --config /tmp/replica_no_warmup.yaml --out "$OUT/slam_no_warmup" \
      --device cuda --no-progress 2>&1 | grep -E "tracking_ms|mapping_ms|fps"
    head -4 "$OUT/slam_no_warmup/timings.csv"
    rm -f "$OUT/slam_no_warmup/map.pt" 2>/dev/null
  fi
fi
if has ab; then
  # Prepare the old tree here first: rm -rf .dev/old_tree && mkdir -p .dev/old_tree &&
  #   git archive OLD_COMMIT wsplat benchmarks | tar -x -C .dev/old_tree; then carry .dev/old_tree.
  OLD=${OLD:-.dev/old_tree}
  new_root=$(pwd)
  for round in $(seq 1 "${ROUNDS:-3}"); do
    for tree in old new; do
      root=$new_root
      [ "$tree" = old ] && root=$OLD
      stage "ab: round $round, $tree tree ($root)"
      (cd "$root" && PYTHONPATH="$(pwd):${PYTHONPATH:-}" python benchmarks/render.py --sizes "${SIZES:-1000000,3000000}" \
        --camera-grad both --json "$OUT/render_${tree}_${round}.json") 2>&1 | grep -v "^Warp"
    done
  done
  python - "$OUT" "${ROUNDS:-3}" <<'PY' | tee "$OUT/ab.txt"
import json, statistics, sys
from pathlib import Path
out, rounds = Path(sys.argv[1]), int(sys.argv[2])
rows = {}
for tree in ("old", "new"):
    for r in range(1, rounds + 1):
        path = out / f"render_{tree}_{r}.json"
        if not path.exists():
            continue
        for row in json.loads(path.read_text()):
            key = (row["n"], row["features"], row["camera_grad"])
            rows.setdefault(key, {}).setdefault(tree, []).append((row["forward"], row["forward_backward"]))
print(f"{'N':>9} {'features':>8} {'cam grad':>8} {'old fwd':>8} {'new fwd':>8} {'old f+b':>8} {'new f+b':>8} {'new/old':>8}")
for (n, f, cam), trees in sorted(rows.items()):
    if "old" not in trees or "new" not in trees:
        continue
    med = {t: (statistics.median(x[0] for x in v), statistics.median(x[1] for x in v)) for t, v in trees.items()}
    print(f"{n:>9} {f:>8} {str(cam):>8} {med['old'][0]:>8.3f} {med['new'][0]:>8.3f} {med['old'][1]:>8.3f} "
          f"{med['new'][1]:>8.3f} {med['new'][1] / med['old'][1]:>8.3f}")
PY
fi

# ---- two threads at once, the real-time mode (issues 16, 27, 28)
if has race; then
  stage "race: concurrency tests on CUDA, this tree"
  timeout 300 python -m pytest tests/wsplat/test_concurrency.py tests/neds_slam/run/test_concurrent.py -q -p no:cacheprovider \
    -k cuda 2>&1 | tee "$OUT/pytest_concurrency.log" | tail -4
  OLD=${OLD:-.dev/old_tree}
  if [ -d "$OLD/wsplat" ]; then
    stage "race: the same wsplat tests on the older tree ($OLD)"
    rm -rf "$OLD/tests" && cp -r tests "$OLD/"
    (cd "$OLD" && timeout 200 python -m pytest tests/wsplat/test_concurrency.py -q -p no:cacheprovider -k cuda \
      2>&1 | tee "$OUT/pytest_concurrency_old.log" | grep -E "passed|failed|^FAILED|Error" | head -8)
  fi
fi
if has concurrent; then
  wait_for_room
  printf 'base: replica\nsemantics:\n  enabled: false\n' > /tmp/nosem.yaml
  printf 'base: replica\nsemantics:\n  enabled: false\nrun:\n  concurrent: true\n' > /tmp/rt.yaml
  printf 'base: replica\nsemantics:\n  enabled: true\n  head: gt\n  features: sim\n  spatial: sensor\n' > /tmp/sem.yaml
  printf 'base: replica\nsemantics:\n  enabled: false\nrun:\n  concurrent: true\ntracking:\n  converge_window: 10\n' > /tmp/rt_exit.yaml
  for name in nosem rt rt_exit sem; do
    stage "concurrent: slam $name 1200x680"
    timeout 200 python -m neds_slam.cli run --data "$ROOM" --config /tmp/$name.yaml --out /tmp/slam_$name --overwrite \
      --device cuda --no-progress > "$OUT/slam_$name.log" 2>&1
    echo "exit $?"; grep -E "ate_rmse|psnr |miou |tracking_ms|mapping_ms|fps|Error|error" "$OUT/slam_$name.log" | head -9
    metrics /tmp/slam_$name semantic_2d_ms_per_frame scff_ms_per_keyframe miou_per_class gpu_peak_mb 2>/dev/null
  done
fi
if has sanitize; then
  for tool in memcheck racecheck; do
    stage "sanitize: compute-sanitizer $tool, two threads rendering at once"
    timeout 240 compute-sanitizer --tool $tool --print-limit 20 python -m pytest tests/wsplat/test_concurrency.py -q \
      -p no:cacheprovider -k "cuda and two_threads_rendering" > "$OUT/sanitizer_$tool.log" 2>&1
    echo "exit $?"; grep -E "ERROR SUMMARY|RACECHECK SUMMARY|passed|failed" "$OUT/sanitizer_$tool.log" | tail -3
  done
  wait_for_room
  stage "sanitize: compute-sanitizer memcheck, concurrent SLAM, 160 x 120, 8 frames"
  printf 'base: synthetic\nsemantics:\n  enabled: false\nmapping:\n  final_iterations: 0\nrun:\n  concurrent: true\n  warmup: false\n' > /tmp/rt_small.yaml
  timeout 300 compute-sanitizer --tool memcheck --print-limit 20 python -m neds_slam.cli run --data "$SMALL_ROOM" --config /tmp/rt_small.yaml \
    --out /tmp/slam_rt_small --overwrite --device cuda --no-progress > "$OUT/sanitizer_slam.log" 2>&1
  echo "exit $?"; grep -E "ERROR SUMMARY|ate_rmse" "$OUT/sanitizer_slam.log" | tail -3
fi
if has realtime; then
  stage "realtime: sweep benchmarks/sweeps/realtime_gpu.yaml"
  timeout 900 python -m neds_slam.cli sweep benchmarks/sweeps/realtime_gpu.yaml --out /tmp/realtime_sweep --no-progress \
    2>&1 | tee "$OUT/sweep.log" | grep -E "done|failed|runs to do"
  cp /tmp/realtime_sweep/summary.* "$OUT/" 2>/dev/null
  sed -n '/Mean over datasets/,/^A mean/p' /tmp/realtime_sweep/summary.md
fi

# ---- the semantic path (issues 12, 27)
if has semtests; then
  stage semtests
  timeout 400 python -m pytest tests/neds_slam/semantics tests/neds_slam/slam/map/test_gaussian_map.py \
    tests/neds_slam/slam/back_end/test_mapping.py tests/neds_slam/slam/map/view_pruning tests/wsplat/test_visibility.py \
    -q -x -p no:cacheprovider -k "cuda or device" 2>&1 | tee "$OUT/pytest_semantics.log" | tail -3
fi
names=""
has semslam && names="nosem sem"
has vcvp && names="$names vcvp"
if [ -n "$names" ]; then
  wait_for_room
  printf 'base: replica\nsemantics:\n  enabled: true\n  head: gt\n  features: sim\n  spatial: sensor\n' > /tmp/replica_sem.yaml
  printf 'base: replica\nsemantics:\n  enabled: false\n' > /tmp/replica_nosem.yaml
  printf 'base: replica\nsemantics:\n  enabled: false\npruning:\n  views:\n    method: vcvp\n    keyframes: 10\n    virtual_views: C\n' > /tmp/replica_vcvp.yaml
  for name in $names; do
    stage "semslam: slam $name"
    timeout 300 python -m neds_slam.cli run --data "$ROOM" --config /tmp/replica_$name.yaml --out "$OUT/slam_$name" \
      --device cuda --no-progress 2>&1 | grep -E "ate_rmse|psnr|depth_l1|miou|tracking_ms|mapping_ms|fps|map_mb|gpu_peak"
    metrics "$OUT/slam_$name" warmup_seconds loop_seconds semantic_2d_ms_per_frame scff_ms_per_keyframe semantic_seconds \
      miou_per_class view_check_ms_per_keyframe view_outliers view_checks
    rm -f "$OUT/slam_$name/map.pt" "$OUT/slam_$name/renders.png"
  done
fi
if has vcvp; then
  stage "vcvp: view pruning cost"
  timeout 200 python benchmarks/view_pruning.py --device cuda --json "$OUT/view_pruning.json" --record "$(records vcvp)" 2>&1 | tail -5
fi
if has ablate; then
  wait_for_room
  stage "ablate scff (noisy head, simulated features) at 1200x680"
  printf 'base: replica\nsemantics:\n  enabled: true\n' > /tmp/replica_ablate.yaml
  timeout 500 python -m neds_slam.cli ablate scff --data "$ROOM" --config /tmp/replica_ablate.yaml --out "$OUT/ablate" \
    --device cuda 2>&1 | grep -E "^\|"
  rm -f "$OUT"/ablate/*/map.pt "$OUT"/ablate/*/renders.png
fi
if has semantics2d; then
  stage semantics2d
  if [ -d .dev/wheels ] && ! python -c "import transformers" 2>/dev/null; then
    # Only the distributions this machine lacks, without dependency resolution (the carried set is cut to
    # what importing the models needs, to fit beside warp's second part in one call).
    for wheel in .dev/wheels/*.whl; do
      dist=$(basename "$wheel" | cut -d- -f1)
      pip show -q "$dist" > /dev/null 2>&1 || pip install -q --no-deps --no-index "$wheel" >> "$OUT/pip.txt" 2>&1
    done
  fi
  python -c "import transformers; print('transformers', transformers.__version__)" 2>/dev/null | tee -a "$OUT/gpu.txt"
  timeout 300 python benchmarks/semantics_2d.py --device cuda --record "$(records semantics2d)" 2>&1 | tee "$OUT/semantics_2d.txt" | tail -7
fi
if has semprofile; then
  wait_for_room
  stage "semprofile: semantic path profile 1200x680"
  timeout 200 python benchmarks/semantic_profile.py "$ROOM" --rows 30 --record "$(records semprofile)" > "$OUT/semantic_profile.txt" 2>&1
  head -12 "$OUT/semantic_profile.txt"
fi
if has semsweep; then
  wait_for_room
  stage "semsweep: issue 27's decoders, heads, Table 6 rows (3 runs at once: mIoU only, not timings)"
  [ -d "$ROOM/semantic_pred" ] || python benchmarks/make_pred_labels.py "$ROOM" | tee "$OUT/pred_head.json"
  cat > /tmp/suspects.yaml <<EOS
description: "Issue 27: synthetic room 1200 x 680, 20 frames, Replica preset, simulated features and heads"
datasets:
  - name: room
    path: $ROOM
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
  python benchmarks/semantic_codes.py /tmp/suspects/*/room --record "$(records semsweep)" > "$OUT/suspects_codes.md" 2>&1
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

# ---- real data (issues 20, 31)
if has realdata; then
  # The redkitchen-dev frames at 640 x 480 with the TUM preset (200 tracking and 30 mapping iterations),
  # the colour registered to the depth camera (calibrate-color's estimate, docs/datasets.md) unless a row
  # says otherwise. RUNS picks rows of the table below by name (default: registered plain); each row is
  #   name | frames (run's --frames) | downscale | YAML lines added to the run's config (';'-separated).
  # The frames (29 MB) and warp's second part (39 MB) exceed one call's 64 MiB, so they go in two parts:
  #   mkdir -p .dev/rk1 .dev/rk2 && cp -r ../shared/data/redkitchen-dev/depth .dev/rk1/ &&
  #   cp -r ../shared/data/redkitchen-dev/{rgb,camera.yaml,groundtruth.txt,README.md} .dev/rk2/
  # call 1 carries .dev/warp_gpu.part00 and .dev/rk1: mkdir -p /tmp/wparts /tmp/rk && cp .dev/warp_gpu.part00
  #   /tmp/wparts/ && cp -r .dev/rk1/* /tmp/rk/
  # call 2 carries .dev/warp_gpu.part01, .dev/warp_on_device.sh and .dev/rk2: source .dev/warp_on_device.sh &&
  #   cp -r .dev/rk2/* /tmp/rk/ && STAGES=realdata RUNS="registered icp" DATA=/tmp/rk bash benchmarks/gpu_visit.sh
  # Each run's metrics lines are printed and a tar of its folder (less its map) goes to $OUT.
  DATA=${DATA:-/tmp/rk}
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
    # Issue 37's back end, each part alone and together, at 320 x 240 (every 2nd frame) and 640 x 480.
    [poses_320_stride2]="::2|2|$REGISTERED;tracking:;  iterations: 40;mapping:;  iterations: 30;  poses: {enabled: true}"
    [poses_lr1e-3_320_stride2]="::2|2|$REGISTERED;tracking:;  iterations: 40;mapping:;  iterations: 30;  poses: {enabled: true, lr_rotation: 0.001, lr_translation: 0.001}"
    [poses_lr3e-3_320_stride2]="::2|2|$REGISTERED;tracking:;  iterations: 40;mapping:;  iterations: 30;  poses: {enabled: true, lr_rotation: 0.003, lr_translation: 0.003}"
    [covis_320_stride2]="::2|2|$REGISTERED;tracking:;  iterations: 40;mapping:;  iterations: 30;keyframes:;  mode: covisibility"
    [loops_320_stride2]="::2|2|$REGISTERED;tracking:;  iterations: 40;mapping:;  iterations: 30;loops:;  enabled: true"
    [backend_320_stride2]="::2|2|$REGISTERED;tracking:;  iterations: 40;mapping:;  iterations: 30;  poses: {enabled: true, lr_rotation: ${POSE_LR:-0.001}, lr_translation: ${POSE_LR:-0.001}};keyframes:;  mode: covisibility;loops:;  enabled: true"
    [backend_60]="::1|1|$REGISTERED;tracking:;  iterations: 60;mapping:;  poses: {enabled: true, lr_rotation: ${POSE_LR:-0.001}, lr_translation: ${POSE_LR:-0.001}};keyframes:;  mode: covisibility;loops:;  enabled: true"
  )
  # ROWS_FILE adds rows from a file, one per line in the same form with the name first
  # (name|frames|downscale|YAML lines); '#' lines are comments. $REGISTERED in a line is expanded.
  if [ -n "${ROWS_FILE:-}" ]; then
    while IFS= read -r line; do
      case "$line" in ''|'#'*) continue ;; esac
      TABLE[${line%%|*}]=${line#*|}
      TABLE[${line%%|*}]=${TABLE[${line%%|*}]//\$REGISTERED/$REGISTERED}
    done < "$ROWS_FILE"
  fi
  for name in ${RUNS:-registered plain}; do
    row=${TABLE[$name]:-}
    [ -n "$row" ] || { echo "no run named $name (known: ${!TABLE[*]})"; continue; }
    IFS='|' read -r frames downscale extra <<< "$row"
    config=/tmp/rk_$name.yaml
    { echo "base: tum"; echo "run:"; echo "  progress: false"; echo "$extra" | tr ';' '\n'; } > "$config"
    stage "realdata: $name (frames $frames, downscale $downscale)"
    timeout "${LIMIT:-290}" python -m neds_slam.cli run --data "$DATA" --config "$config" --out "$OUT/rk_$name" \
      --frames "$frames" --downscale "$downscale" --device cuda --no-progress > "$OUT/rk_$name.log" 2>&1
    rc=$?
    grep -E "ate_rmse|ate_splatam|psnr|depth_l1|tracking_ms|mapping_ms|fps|gpu_peak|gaussians|diverge|recovered|skipped" "$OUT/rk_$name.log"
    [ $rc -eq 0 ] || { echo "exit $rc; the log's end:"; tail -15 "$OUT/rk_$name.log"; }
    rm -f "$OUT/rk_$name/map.pt" "$OUT/rk_$name"/checkpoint*
    tar czf "$OUT/rk_$name.tgz" -C "$OUT" "rk_$name" && rm -rf "$OUT/rk_$name"
  done
fi
stage done
