"""Compiles every wsplat kernel and the SLAM's fused kernels for a CUDA architecture with NVRTC, on a machine without a GPU.

    python benchmarks/compile_cuda.py [--arch 90] [--channels 3] [--out /tmp/wsplat_ptx]

Catches CUDA-only compile errors (native snippets, tile code) before any device time is spent, and prints
per-kernel facts read from the PTX that decide speed: local-memory traffic (spills), compare-and-swap loops,
barriers and global atomics.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import warp as wp

import wsplat  # noqa: F401  (initialises Warp quietly)
from wsplat.kernels import binning, projection
from wsplat.kernels.composite import composite_tiles_kernel
from wsplat.kernels.composite_backward import composite_tiles_backward_kernel
from wsplat.kernels.composite_batched import composite_tiles_culled_kernel, composite_tiles_warp_backward_kernel
from wsplat.kernels.splat_records import gather_splat_records_kernel

from neds_slam.kernels import adam, mapping_loss, pose, tracking_loss

sys.path.insert(0, str(Path(__file__).resolve().parent))
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402

PATTERNS = {
    "local ld/st": r"\b(ld|st)\.local",
    "CAS": r"\batom\.[a-z.]*cas",
    "barriers": r"\bbar(rier)?\.sync",
    "global atomics": r"\b(red|atom)\.global",
    "shuffles": r"\bshfl\.sync",
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arch", type=int, default=90)
    parser.add_argument("--channels", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("/tmp/wsplat_ptx"))
    parser.add_argument("--only", type=int, default=None, help="compile only the first N modules (a quick check)")
    add_record_option(parser)
    args = parser.parse_args(argv)
    ch = args.channels
    modules = [projection, binning] + [k.module for k in (
        composite_tiles_kernel(ch), composite_tiles_backward_kernel(ch),
        composite_tiles_culled_kernel(ch, 1024, min_blocks_per_sm=4, compact_warps=True),  # the default
        composite_tiles_warp_backward_kernel(ch, 1024, min_blocks_per_sm=3, compact_warps=True),  # the default
        composite_tiles_warp_backward_kernel(ch, 1024, appearance=False, min_blocks_per_sm=3, compact_warps=True),
        gather_splat_records_kernel(ch),
        *(projection.project_gaussians_backward_kernel(camera, gaussians)
          for camera, gaussians in ((True, True), (False, True), (True, False))))]
    # The SLAM's fused steps (tiled kernels whose CUDA form differs from the CPU one the tests run).
    modules += [wp.get_module(m.__name__) for m in (tracking_loss, mapping_loss, adam, pose)]
    modules = modules[: args.only]
    print(f"{'module':<60} " + " ".join(f"{k:>14}" for k in PATTERNS))
    rows = []
    for index, module in enumerate(modules):
        module_dir = args.out / f"{index:02d}"  # one folder per module, so its PTX is the only file there
        wp.compile_aot_module(module, arch=args.arch, module_dir=module_dir, use_ptx=True)
        name = getattr(module, "__name__", None) or getattr(module, "name", str(module))
        text = "".join(p.read_text(errors="replace") for p in sorted(module_dir.glob("*.ptx")))
        counts = [len(re.findall(pattern, text)) for pattern in PATTERNS.values()]
        print(f"{name[:60]:<60} " + " ".join(f"{c:>14}" for c in counts))
        rows.append({"module": name, "arch": args.arch, "channels": ch,
                     **{re.sub(r"[^a-z]+", "_", key.lower()).strip("_"): c for key, c in zip(PATTERNS, counts)}})
    write_if_asked(args.record, "compile_cuda", rows, script=__file__, argv=argv,
                   notes="PTX instruction counts per module (NVRTC, no GPU needed)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
