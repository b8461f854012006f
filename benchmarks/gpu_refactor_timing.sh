#!/usr/bin/env bash
# One GPU visit for issue 15: the renderer after the code-health refactor against the tree before it
# (commit 79c9597), alternating in one call on one card, so both see the same clocks and driver.
# Prepare the old tree here first: rm -rf .dev/old_tree && mkdir -p .dev/old_tree &&
#   git archive 79c9597 wsplat benchmarks | tar -x -C .dev/old_tree
# then carry .dev/old_tree with .dev/warp_on_device.sh and run after `source .dev/warp_on_device.sh`.
# Prints a table of fwd+bwd medians (ms) per tree and round; JSON rows go to $OUT.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
OLD=${OLD:-.dev/old_tree}
ROUNDS=${ROUNDS:-3}
SIZES=${SIZES:-1000000,3000000}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$OUT/gpu.txt"
new_root=$(pwd)
for round in $(seq 1 "$ROUNDS"); do
  for tree in old new; do
    root=$new_root
    [ "$tree" = old ] && root=$OLD
    echo "=== round $round, $tree tree ($root)"
    (cd "$root" && PYTHONPATH="$(pwd):${PYTHONPATH:-}" python benchmarks/render.py --sizes "$SIZES" --camera-grad both \
      --json "$OUT/render_${tree}_${round}.json") 2>&1 | grep -v "^Warp"
  done
done
python - "$OUT" "$ROUNDS" <<'PY'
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
