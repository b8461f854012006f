"""Times wsplat.render on the room scene: forward, and forward + backward, median over repeats.

    python benchmarks/render.py                    # CUDA if present: N = 100k, 1M, 3M at 1200 x 680
    python benchmarks/render.py --device cpu       # CPU at 160 x 120
    python benchmarks/render.py --profile          # per-kernel CUDA times of one forward + backward
    python benchmarks/render.py --host             # host-side cost per render (a tiny scene)
    python benchmarks/render.py --timeline         # when each step of one render is issued and done (CUDA)
    python benchmarks/render.py --camera-grad both # fwd+bwd with and without a camera_from_world gradient
    python benchmarks/render.py --ncu-run --sizes 3000000   # three forward + backward, nothing timed: for ncu

Prints a table; --json PATH also writes the numbers, --record PATH a results record (benchmarks/toolkit/results.py).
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
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402
from toolkit.scenes import make_case  # noqa: E402
from toolkit.timing import measure, per_call_us  # noqa: E402


def run_case(n, width, height, feature_dim, device, warmup, repeats, camera_grad: bool = False):
    """Median forward and forward + backward ms of one case; with camera_grad, camera_from_world needs a
    gradient too (tracking's or pose refinement's case: the projection backward then sums it)."""
    params, view, K, cot = make_case(n, width, height, feature_dim, device)
    view = view.clone().requires_grad_(camera_grad)

    def forward():
        return wsplat.render(params["means"], params["opacities"], params["colors"], view, K, width, height,
                             radii=params["radii"], features=params.get("features"))

    def forward_backward():
        out = forward()
        loss = (out.color * cot["color"]).sum() + (out.depth * cot["depth"]).sum()
        if out.features is not None:
            loss = loss + (out.features * cot["features"]).sum()
        loss.backward()

    results = {}
    for name, fn in (("forward", lambda: forward()), ("forward_backward", forward_backward)):
        with torch.no_grad() if name == "forward" else torch.enable_grad():
            timing = measure(fn, device, warmup=warmup, repeats=repeats)
        results[name] = timing.median_ms
        results[f"{name}_min"], results[f"{name}_max"] = timing.min_ms, timing.max_ms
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


def ncu_run(n, width, height, device, iterations: int = 3):
    """Forward + backward `iterations` times and nothing else, for a profiler that replays kernels (ncu
    with --launch-skip picks one iteration's compositing kernels)."""
    params, view, K, cot = make_case(n, width, height, 0, device)
    for _ in range(iterations):
        out = wsplat.render(params["means"], params["opacities"], params["colors"], view, K, width, height, radii=params["radii"])
        ((out.color * cot["color"]).sum() + (out.depth * cot["depth"]).sum()).backward()
    torch.cuda.synchronize(device)


def _time_to_first_launch(fn, iterations: int, prepare=lambda: None) -> float:
    """Median microseconds from calling fn(prepare()) to its first wsplat kernel launch being issued
    (prepare's own time and launches not counted)."""
    from wsplat import launcher
    original = launcher.launch
    first = []

    def stamped(*args, **kwargs):
        if not first:
            first.append(time.perf_counter())
        return original(*args, **kwargs)

    delays = []
    try:
        for _ in range(iterations):
            argument = prepare()
            launcher.launch = stamped
            first.clear()
            t0 = time.perf_counter()
            fn(argument)
            delays.append((first[0] - t0) * 1e6)
            launcher.launch = original
    finally:
        launcher.launch = original
    return statistics.median(delays)


def host_overhead(device, iterations: int = 200):
    """Per-call time of a render too small for the GPU to matter (20 Gaussians, 32 x 32): the host-side
    cost of one forward and of one forward + backward, then the Python functions that take it. Returns
    the measured rows (microseconds)."""
    import cProfile
    import pstats
    params, view, K, cot = make_case(20, 32, 32, 0, device)

    def forward_backward():
        out = wsplat.render(params["means"], params["opacities"], params["colors"], view, K, 32, 32, radii=params["radii"])
        ((out.color * cot["color"]).sum() + (out.depth * cot["depth"]).sum()).backward()

    def forward():
        with torch.no_grad():
            wsplat.render(params["means"], params["opacities"], params["colors"], view, K, 32, 32, radii=params["radii"])

    rows = []
    for fn in (forward, forward_backward):
        us = per_call_us(fn, device, warmup=10, iterations=iterations)
        rows.append({"case": f"host overhead, {fn.__name__}", "per_call_us": us})
        print(f"host overhead, {fn.__name__}: {us:.0f} us per call")
    first_forward = _time_to_first_launch(lambda _: forward(), iterations)
    rows.append({"case": "render() to its first launch, median", "per_call_us": first_forward})
    print(f"host time from render() to its first kernel launch (the GPU idles for it in a timed render): "
          f"{first_forward:.0f} us, median")

    def loss():
        out = wsplat.render(params["means"], params["opacities"], params["colors"], view, K, 32, 32, radii=params["radii"])
        return (out.color * cot["color"]).sum() + (out.depth * cot["depth"]).sum()

    first_backward = _time_to_first_launch(lambda value: value.backward(), iterations, loss)
    rows.append({"case": "loss.backward() to the backward's first launch, median", "per_call_us": first_backward})
    print(f"host time from loss.backward() to the backward's first kernel launch: {first_backward:.0f} us, median")
    profiler = cProfile.Profile()
    profiler.enable()
    for _ in range(iterations):
        forward_backward()
    profiler.disable()
    pstats.Stats(profiler).sort_stats("tottime").print_stats(18)
    return rows


def timeline(n, width, height, feature_dim, device):
    """One forward + backward with every Warp launch, sort, scan and host read wrapped: for each, when
    the host issued it, how long the host took, and when the GPU finished it (CUDA events), all in ms
    from the start. Where the GPU finishes a step just after the host issued it, the GPU waits on the host."""
    import warp as wp

    from wsplat import launcher
    from wsplat.rasterize import Rasterization
    params, view, K, cot = make_case(n, width, height, feature_dim, device)

    def step():
        out = wsplat.render(params["means"], params["opacities"], params["colors"], view, K, width, height,
                            radii=params["radii"], features=params.get("features"))
        loss = (out.color * cot["color"]).sum() + (out.depth * cot["depth"]).sum()
        loss.backward()

    for _ in range(3):
        step()
    torch.cuda.synchronize()
    log = []

    def wrap(owner, name, label):
        original = getattr(owner, name)

        def wrapped(*args, **kwargs):
            t0 = time.perf_counter()
            result = original(*args, **kwargs)
            t1 = time.perf_counter()
            event = torch.cuda.Event(enable_timing=True)
            event.record()
            kernel = args[0] if args else kwargs.get("kernel")
            log.append((label(kernel), t0, t1, event))
            return result
        setattr(owner, name, wrapped)
        return original

    originals = [
        (launcher, "launch", wrap(launcher, "launch", lambda k: getattr(k, "key", "launch")[:40])),
        (wp, "launch", wrap(wp, "launch", lambda k: getattr(k, "key", "launch")[:40])),
        (wp, "launch_tiled", wrap(wp, "launch_tiled", lambda k: getattr(k, "key", "launch_tiled")[:40])),
        (wp.utils, "radix_sort_pairs", wrap(wp.utils, "radix_sort_pairs", lambda _: "radix_sort_pairs")),
        (wp.utils, "array_scan", wrap(wp.utils, "array_scan", lambda _: "array_scan")),
        (torch.Tensor, "item", wrap(torch.Tensor, "item", lambda _: "host read (.item)")),
        (torch.Tensor, "backward", wrap(torch.Tensor, "backward", lambda _: "loss.backward() returns")),
        (wsplat, "render", wrap(wsplat, "render", lambda _: "wsplat.render")),
    ]
    # wsplat's host-side steps, so that the host's path between launches can be read off too.
    originals += [(Rasterization, name, wrap(Rasterization, name, lambda _, name=name: f"Rasterization.{name}"))
                  for name in ("forward", "_project", "_allocate_images", "_bin_and_sort", "_composite", "backward",
                               "_backward_composite", "_launch_composite_backward", "_backward_projection")
                  if hasattr(Rasterization, name)]
    start = torch.cuda.Event(enable_timing=True)
    start.record()
    t_start = time.perf_counter()
    step()
    end = torch.cuda.Event(enable_timing=True)
    end.record()
    t_end = time.perf_counter()
    torch.cuda.synchronize()
    for owner, name, original in originals:
        setattr(owner, name, original)
    print(f"timeline of one forward + backward, N = {n}, {feature_dim} features (ms from the start)")
    print(f"{'step':<42} {'host issued':>12} {'host took':>10} {'GPU done':>9}")
    for label, t0, t1, event in sorted(log, key=lambda entry: entry[1]):  # by when the host entered it
        print(f"{label:<42} {(t0 - t_start) * 1e3:>12.3f} {(t1 - t0) * 1e3:>10.3f} {start.elapsed_time(event):>9.3f}")
    print(f"{'end':<42} {(t_end - t_start) * 1e3:>12.3f} {'':>10} {start.elapsed_time(end):>9.3f}")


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
                        help="comma-separated compositing variants to compare (simple,culled); default: the library's")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--camera-grad", choices=("no", "yes", "both"), default="no",
                        help="whether camera_from_world needs a gradient (tracking); both: a row for each, alternated")
    parser.add_argument("--host", action="store_true", help="measure the host-side cost per render instead")
    parser.add_argument("--host-iterations", type=int, default=200, help="calls per --host measurement")
    parser.add_argument("--timeline", action="store_true", help="print when each step of one render is issued and done")
    parser.add_argument("--ncu-run", action="store_true",
                        help="only run three forward + backward passes of the last size (to run under ncu)")
    parser.add_argument("--batched-forward-channels", type=int, default=None,
                        help="override every batched variant's max_forward_channels (widest render using the batched forward)")
    add_record_option(parser)
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    cuda = device.type == "cuda"
    width = args.width or (1200 if cuda else 160)
    height = args.height or (680 if cuda else 120)
    sizes = args.sizes or ([100_000, 1_000_000, 3_000_000] if cuda else [10_000, 100_000])
    if args.host:
        rows = host_overhead(device, args.host_iterations)
        write_if_asked(args.record, "render", [{"device": str(device), **row} for row in rows], script=__file__,
                       argv=argv, notes="render.py --host: host-side cost of a 20-Gaussian 32 x 32 render")
        return 0
    if args.timeline:
        for n in sizes:
            timeline(n, width, height, 0, device)
        return 0
    import wsplat.settings
    import wsplat.variants
    if args.batched_forward_channels is not None:
        from dataclasses import replace
        for name, variant in wsplat.variants.BATCHED_VARIANTS.items():
            wsplat.variants.BATCHED_VARIANTS[name] = replace(variant, max_forward_channels=args.batched_forward_channels)
    if args.profile:
        profile_case(sizes[-1], width, height, 0, device)
        return 0
    if args.ncu_run:
        ncu_run(sizes[-1], width, height, device)
        return 0
    name = torch.cuda.get_device_name(device) if cuda else "CPU"
    print(f"wsplat.render room scene, {width} x {height}, {name}, median of {args.repeats} after {args.warmup} warm-up")
    variants = args.variants.split(",") if args.variants else [None]  # None: the device's default
    camera_grads = {"no": [False], "yes": [True], "both": [False, True]}[args.camera_grad]
    print(f"{'N':>10} {'channels':>18} {'variant':>8} {'camera grad':>11} {'forward ms':>11} {'fwd+bwd ms':>11} "
          f"{'coverage':>9}")
    rows = []
    for n in sizes:
        for feature_dim, label in ((0, "color+depth+alpha"), (3, "+3 features")):
            for variant in variants:
                for camera_grad in camera_grads:
                    wsplat.settings.configure(composite=variant)
                    r = run_case(n, width, height, feature_dim, device, args.warmup, args.repeats, camera_grad)
                    rows.append(dict(n=n, features=feature_dim, width=width, height=height, device=name,
                                     variant=variant, camera_grad=camera_grad, **r))
                    print(f"{n:>10} {label:>18} {variant or 'default':>8} {'yes' if camera_grad else 'no':>11} "
                          f"{r['forward']:>11.3f} {r['forward_backward']:>11.3f} {r['coverage']:>9.2f}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2))
    write_if_asked(args.record, "render", [_record_row(row) for row in rows], script=__file__, argv=argv)
    return 0


def _record_row(row: dict) -> dict:
    """A --json row in the results schema's units (ms keys suffixed, the variant named)."""
    out = {key: row[key] for key in ("n", "features", "width", "height", "camera_grad", "coverage")}
    out["variant"] = row["variant"] or "default"
    for name in ("forward", "forward_backward"):
        out[f"{name}_median_ms"] = row[name]
        out[f"{name}_min_ms"], out[f"{name}_max_ms"] = row[f"{name}_min"], row[f"{name}_max"]
    return out


if __name__ == "__main__":
    sys.exit(main())
