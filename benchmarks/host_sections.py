"""Where the host's time goes in one forward + backward of a render too small for the GPU to matter.

    python benchmarks/host_sections.py [cuda|cpu] [--iterations 500] [--record PATH]

Wraps wsplat's host-side steps (Rasterization's methods, the launcher, the allocations, the argument
views) in perf_counter timers and prints each one's inclusive microseconds per forward + backward of a
20-Gaussian 32 x 32 render, averaged over 500 iterations (after 30 untimed). The wrappers add their own time, so the
numbers are upper bounds; they say which steps to look at, not what a render costs (render.py --host).
On the CPU a launch includes running the kernel.
"""

from __future__ import annotations

import argparse
import collections
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wsplat  # noqa: E402
import wsplat.launcher as launcher  # noqa: E402
import wsplat.buffers as buffers  # noqa: E402
import wsplat.rasterize as rasterize  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402
from toolkit.scenes import make_case  # noqa: E402
from toolkit.timing import per_call_us  # noqa: E402

STEPS = ("forward", "_scene_views", "_project", "_allocate_images", "_bin_and_sort", "_composite", "backward",
         "_backward_composite", "_launch_composite_backward", "_backward_projection", "_gather_records", "__init__")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("device", nargs="?", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--iterations", type=int, default=500)
    add_record_option(parser)
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    params, view, K, cot = make_case(20, 32, 32, 0, device)
    seconds: dict[str, float] = collections.defaultdict(float)
    calls: dict[str, int] = collections.defaultdict(int)

    def timed(owner, name: str, label: str) -> None:
        original = getattr(owner, name)

        def wrapper(*args, **kwargs):
            t0 = time.perf_counter()
            result = original(*args, **kwargs)
            seconds[label] += time.perf_counter() - t0
            calls[label] += 1
            return result
        setattr(owner, name, wrapper)

    for name in STEPS:
        if hasattr(rasterize.Rasterization, name):
            timed(rasterize.Rasterization, name, f"Rasterization.{name}")
    timed(rasterize, "radix_sort_pairs", "radix sort")
    for name in ("empty", "zeros", "zeros_parts", "view"):
        timed(buffers.BufferArena, name, f"BufferArena.{name}")
    timed(launcher, "launch", "launcher.launch")
    timed(wsplat, "render", "wsplat.render")

    def step():
        out = wsplat.render(params["means"], params["opacities"], params["colors"], view, K, 32, 32, radii=params["radii"])
        loss = (out.color * cot["color"]).sum() + (out.depth * cot["depth"]).sum()
        t0 = time.perf_counter()
        loss.backward()
        seconds["loss.backward()"] += time.perf_counter() - t0
        calls["loss.backward()"] += 1

    for _ in range(30):  # untimed: compilation, allocator, caches
        step()
    seconds.clear()
    calls.clear()
    iterations = args.iterations
    total = per_call_us(step, device, warmup=0, iterations=iterations)
    print(f"fwd+bwd host total {total:.0f} us per iteration (wrappers included), {device}")
    rows = [{"section": "fwd+bwd total (wrappers included)", "per_iteration_us": total, "calls_per_iteration": 1.0}]
    for label in sorted(seconds, key=lambda k: -seconds[k]):
        print(f"  {label:<40} {seconds[label] / iterations * 1e6:8.1f} us  ({calls[label] / iterations:.0f} calls)")
        rows.append({"section": label, "per_iteration_us": seconds[label] / iterations * 1e6,
                     "calls_per_iteration": calls[label] / iterations})
    write_if_asked(args.record, "host_sections", [{"device": str(device), **row} for row in rows],
                   script=__file__, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
