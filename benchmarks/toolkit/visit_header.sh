# The shared header of the visit scripts (benchmarks/gpu_visit.sh, benchmarks/ray_scaling.sh); sourced,
# not run. It sets the shell options, $OUT (default /tmp/out), the stage helpers, and writes $OUT/gpu.txt:
# the card and driver (or the CPU where there is none), the torch and warp versions, and the tree.
set -uo pipefail
export PYTHONUNBUFFERED=1
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"

# has NAME: whether NAME is one of the comma-separated $STAGES.
has() { [[ ",${STAGES:-}," == *",$1,"* ]]; }

# stage LABEL: a heading in the output, and a line in $OUT/stages.txt, so that when the machine is taken
# away mid-call what came back says how far the visit got.
stage() { echo "=== $1 $(date +%T)"; echo "$(date +%T) $1" >> "$OUT/stages.txt"; }

# check_stages KNOWN...: exits 2, in one line, when $STAGES names a stage not among KNOWN.
check_stages() {
  local name known
  for name in ${STAGES//,/ }; do
    for known in "$@"; do [ "$name" = "$known" ] && continue 2; done
    echo "unknown stage '$name' (known: $*)" >&2
    exit 2
  done
}

# write_header: what ran the visit, to $OUT/gpu.txt (and the terminal).
write_header() {
  {
    if command -v nvidia-smi > /dev/null 2>&1; then
      nvidia-smi --query-gpu=name,driver_version,memory.total,clocks.sm --format=csv,noheader
    else
      echo "no NVIDIA GPU: $(nproc)-core CPU, $(grep -m1 'model name' /proc/cpuinfo 2>/dev/null | cut -d: -f2- | xargs)"
    fi
    python -c "import torch, warp; print('torch', torch.__version__, 'warp', warp.__version__)" 2>/dev/null
    local dirty=""
    [ -n "$(git status --porcelain --untracked-files=no 2>/dev/null)" ] && dirty="+dirty"
    git log -1 --format="tree %h$dirty (this clone's HEAD; a carried working tree may be newer: name its commit in the notes)" 2>/dev/null
  } | tee -a "$OUT/gpu.txt"
}
