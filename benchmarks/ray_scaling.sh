#!/usr/bin/env bash
# Times one sweep three ways on this machine: one run at a time (--workers 1), local workers (--workers N),
# and a Ray cluster started here (one task per GPU, or per CPU without GPUs). Prints the wall times, the
# speed-ups and each way's summary table. Usage: bash benchmarks/ray_scaling.sh SPEC [N]
#   N: workers and Ray slots (default: the GPUs, else the CPU cores). Outputs go to ${OUT:-/tmp/out}, with
#   gpu.txt saying what ran it. Not a stage of gpu_visit.sh: it takes a sweep and runs on a CPU machine too.
SPEC=${1:?usage: ray_scaling.sh SPEC [N]}
source "$(dirname "$0")/toolkit/visit_header.sh"
write_header
GPUS=$(python -c "import torch; print(torch.cuda.device_count())")
N=${2:-$([ "$GPUS" -gt 0 ] && echo "$GPUS" || nproc)}
WORK=${WORK:-/tmp/ray_scaling}
rm -rf "$WORK" && mkdir -p "$WORK"
# The datasets once, outside the timings (a sweep writes its synthetic datasets before dispatching).
python - "$SPEC" "$WORK/data" <<'PY'
import sys
from pathlib import Path
from neds_slam.sweeps.plan import plan_runs
from neds_slam.sweeps.runner import make_synthetic_datasets
from neds_slam.sweeps.spec import read_spec
spec = read_spec(Path(sys.argv[1]))
make_synthetic_datasets(spec, plan_runs(spec, Path(sys.argv[2])))
PY
timed() {  # name, then the sweep's extra arguments
  local name=$1; shift
  mkdir -p "$WORK/$name" && ln -s "$WORK/data/datasets" "$WORK/$name/datasets"
  local start=$(date +%s.%N)
  python -m neds_slam.cli sweep "$SPEC" --out "$WORK/$name" --no-progress "$@" > "$OUT/$name.log" 2>&1
  local rc=$?
  local end=$(date +%s.%N)
  printf '%s %.1f rc=%s\n' "$name" "$(echo "$end - $start" | bc)" "$rc" | tee -a "$OUT/walltimes.txt"
  cp "$WORK/$name/summary.md" "$OUT/summary_$name.md" 2>/dev/null
}
: > "$OUT/walltimes.txt"
timed one_at_a_time --workers 1
timed local_workers --workers "$N"
if [ "$GPUS" -gt 0 ]; then ray start --head --num-gpus "$N" > "$OUT/ray_start.log" 2>&1
else ray start --head --num-cpus "$N" --num-gpus 0 > "$OUT/ray_start.log" 2>&1; fi
timed ray --ray auto
ray stop > /dev/null 2>&1
python - "$OUT/walltimes.txt" "$N" <<'PY'
import sys
times = {line.split()[0]: float(line.split()[1]) for line in open(sys.argv[1])}
n = int(sys.argv[2])
base = times["one_at_a_time"]
for name, seconds in times.items():
    speedup = base / seconds
    print(f"{name:<14} {seconds:8.1f} s   speed-up {speedup:4.2f}   efficiency over {n} slots {speedup / n:4.2f}")
PY
for name in one_at_a_time local_workers ray; do
  echo "--- $name"; sed -n '/Mean over datasets/,/^A mean/p' "$OUT/summary_$name.md" 2>/dev/null | sed -n '3,20p'
done
