"""Times wsplat.render on the room scene: forward, and forward + backward, median over repeats.

    python benchmarks/render.py                    # CUDA if present: N = 100k, 1M, 3M at 1200 x 680
    python benchmarks/render.py --device cpu       # CPU at 160 x 120
    python benchmarks/render.py --profile          # per-kernel CUDA times of one forward + backward

Prints a table; --json PATH also writes the numbers.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wsplat  # noqa: E402
from room_scene import replica_camera, room_gaussians  # noqa: E402


def _timer(device: torch.device):
    """A function that times fn() in milliseconds: CUDA events on GPU, perf_counter on CPU."""
    if device.type == "cuda":
        def timed(fn):
            start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
            start.record()
            fn()
            end.record()
            end.synchronize()
            return start.elapsed_time(end)
    else:
        def timed(fn):
            t0 = time.perf_counter()
            fn()
            return (time.perf_counter() - t0) * 1e3
    return timed


def make_case(n: int, width: int, height: int, feature_dim: int, device: torch.device, seed: int = 0):
    """Parameters (requiring grad), camera and cotangents of one benchmark case."""
    K = replica_camera(width, height).to(device)
    params = room_gaussians(n, focal=float(K[0, 0]), seed=seed, device=device)
    if feature_dim:
        params["features"] = torch.rand(n, feature_dim, generator=torch.Generator().manual_seed(seed + 1)).to(device)
    params = {k: v.requires_grad_(True) for k, v in params.items()}
    gen = torch.Generator().manual_seed(seed + 2)
    cot = dict(color=torch.randn(height, width, 3, generator=gen).to(device),
               depth=torch.randn(height, width, generator=gen).to(device))
    if feature_dim:
        cot["features"] = torch.randn(height, width, feature_dim, generator=gen).to(device)
    return params, torch.eye(4, device=device), K, cot


def run_case(n, width, height, feature_dim, device, warmup, repeats):
    params, view, K, cot = make_case(n, width, height, feature_dim, device)

    def forward():
        return wsplat.render(params["means"], params["opacities"], params["colors"], view, K, width, height,
                             radii=params["radii"], features=params.get("features"))

    def forward_backward():
        out = forward()
        loss = (out.color * cot["color"]).sum() + (out.depth * cot["depth"]).sum()
        if out.features is not None:
            loss = loss + (out.features * cot["features"]).sum()
        loss.backward()

    timed = _timer(device)
    results = {}
    for name, fn in (("forward", lambda: forward()), ("forward_backward", forward_backward)):
        with torch.no_grad() if name == "forward" else torch.enable_grad():
            for _ in range(warmup):
                fn()
            results[name] = statistics.median(timed(fn) for _ in range(repeats))
    with torch.no_grad():
        out = forward()
    results["coverage"] = float((out.alpha > 0.5).float().mean())
    return results


def profile_case(n, width, height, feature_dim, device):
    """Prints the CUDA kernels of one forward + backward, by total time."""
    from torch.profiler import ProfilerActivity, profile
    params, view, K, cot = make_case(n, width, height, feature_dim, device)
    for _ in range(3):
        out = wsplat.render(params["means"], params["opacities"], params["colors"], view, K, width, height, radii=params["radii"])
        ((out.color * cot["color"]).sum() + (out.depth * cot["depth"]).sum()).backward()
    torch.cuda.synchronize()
    with profile(activities=[ProfilerActivity.CPU, ProfilerActivity.CUDA]) as prof:
        out = wsplat.render(params["means"], params["opacities"], params["colors"], view, K, width, height, radii=params["radii"])
        ((out.color * cot["color"]).sum() + (out.depth * cot["depth"]).sum()).backward()
        torch.cuda.synchronize()
    print(prof.key_averages().table(sort_by="cuda_time_total", row_limit=20))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--sizes", type=lambda s: [int(float(x)) for x in s.split(",")], default=None,
                        help="comma-separated N (default 100k,1M,3M on CUDA; 10k,100k on CPU)")
    parser.add_argument("--width", type=int, default=None)
    parser.add_argument("--height", type=int, default=None)
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--variants", default=None,
                        help="comma-separated compositing variants to compare (simple,warp); default: the library's")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    cuda = device.type == "cuda"
    width = args.width or (1200 if cuda else 160)
    height = args.height or (680 if cuda else 120)
    sizes = args.sizes or ([100_000, 1_000_000, 3_000_000] if cuda else [10_000, 100_000])
    if args.profile:
        profile_case(sizes[-1], width, height, 0, device)
        return 0
    name = torch.cuda.get_device_name(device) if cuda else "CPU"
    print(f"wsplat.render room scene, {width} x {height}, {name}, median of {args.repeats} after {args.warmup} warm-up")
    import wsplat.rasterize as rasterize
    variants = args.variants.split(",") if args.variants else [rasterize.COMPOSITE_VARIANT]
    print(f"{'N':>10} {'channels':>18} {'variant':>8} {'forward ms':>11} {'fwd+bwd ms':>11} {'coverage':>9}")
    rows = []
    for n in sizes:
        for feature_dim, label in ((0, "color+depth+alpha"), (3, "+3 features")):
            for variant in variants:
                rasterize.COMPOSITE_VARIANT = variant
                r = run_case(n, width, height, feature_dim, device, args.warmup, args.repeats)
                rows.append(dict(n=n, features=feature_dim, width=width, height=height, device=name, variant=variant, **r))
                print(f"{n:>10} {label:>18} {variant:>8} {r['forward']:>11.3f} {r['forward_backward']:>11.3f} "
                      f"{r['coverage']:>9.2f}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
