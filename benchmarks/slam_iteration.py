"""Times one tracking iteration and one mapping iteration of neds_slam on the room scene.

    python benchmarks/slam_iteration.py                  # CUDA: N = 1M at 1200 x 680, Replica preset
    python benchmarks/slam_iteration.py --device cpu --n 20000 --width 160 --height 120
    python benchmarks/slam_iteration.py --profile        # where the time of a tracking iteration goes
    python benchmarks/slam_iteration.py --host-profile   # where the host time of tracking and mapping goes

The map is the render benchmark's room (isotropic Gaussians on the walls); the frame to track is its own
render at the origin, and tracking starts 1 cm and 0.5 degrees off. Numbers are wall time per iteration
(the whole optimisation call, synchronised, divided by its iterations), after a warm-up call.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wsplat  # noqa: E402
from neds_slam.configs import load_config  # noqa: E402
from neds_slam.slam.back_end.mapping import optimise_map  # noqa: E402
from neds_slam.slam.front_end.tracking import track_frame  # noqa: E402
from neds_slam.slam.map.gaussian_map import GaussianMap  # noqa: E402
from neds_slam.slam.view import View  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402
from toolkit.scenes import room_at_replica_camera, yaw_pose  # noqa: E402
from toolkit.timing import measure, synchronise  # noqa: E402


def wall_seconds(fn, device: torch.device, warmup: int = 0, repeats: int = 1) -> float:
    """Median synchronised host wall seconds of fn() (host wall time: the host-busy column subtracts the
    host's blocked time from it)."""
    return measure(fn, device, warmup=warmup, repeats=repeats, wall_clock=True).median_ms / 1e3


class SyncWaitMeter:
    """Accumulates the host time spent blocked in Tensor.item() (the renderer's one host read per render):
    wall time minus this is the host's own work, so it tells whether an iteration is host- or GPU-bound."""

    def __init__(self):
        self.blocked = 0.0
        self._original = None

    def __enter__(self):
        self._original = original = torch.Tensor.item

        def item(tensor):
            start = time.perf_counter()
            value = original(tensor)
            self.blocked += time.perf_counter() - start
            return value
        torch.Tensor.item = item
        return self

    def __exit__(self, *exc):
        torch.Tensor.item = self._original


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--n", type=int, default=1_000_000)
    parser.add_argument("--width", type=int, default=1200)
    parser.add_argument("--height", type=int, default=680)
    parser.add_argument("--config", default="replica")
    parser.add_argument("--profile", action="store_true")
    parser.add_argument("--host-profile", action="store_true",
                        help="cProfile of the host side of one tracking and one mapping call (where host time goes)")
    parser.add_argument("--repeats", type=int, default=1, help="timed calls of each stage (the median is printed)")
    add_record_option(parser)
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    config = load_config(args.config)
    K, scene = room_at_replica_camera(args.n, args.width, args.height, device)
    gmap = GaussianMap.from_tensors(scene["means"], scene["radii"], scene["opacities"], scene["colors"])
    identity = torch.eye(4, device=device)
    with torch.no_grad():
        target = wsplat.render(scene["means"], scene["opacities"], scene["colors"], identity, K, args.width, args.height,
                               radii=scene["radii"])
    depth = target.depth / target.alpha.clamp(min=1e-6) * (target.alpha > 0.5)
    start_pose = yaw_pose(0.5, x_m=0.01, device=device)  # 1 cm and 0.5 degrees away from the identity
    rendered = gmap.render_tensors()

    def track():
        return track_frame(rendered, target.color, depth, K, start_pose, config.tracking)

    view = View(frame_index=0, color=target.color, depth=depth, camera_from_world=identity)
    generator = torch.Generator().manual_seed(0)

    def map_once():
        optimise_map(gmap, [view], K, config.mapping, generator=generator)

    if args.profile:
        from torch.profiler import ProfilerActivity, profile
        track()
        with profile(activities=[ProfilerActivity.CPU, ProfilerActivity.CUDA] if device.type == "cuda"
                     else [ProfilerActivity.CPU]) as prof:
            track()
            synchronise(device)
        print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=25))
        return 0
    if args.host_profile:
        import cProfile
        import pstats
        for name, fn in (("tracking", track), ("mapping", map_once)):
            wall_seconds(fn, device)
            profiler = cProfile.Profile()
            profiler.enable()
            wall_seconds(fn, device)
            profiler.disable()
            print(f"--- {name}: host functions by own time (one call)")
            pstats.Stats(profiler).sort_stats("tottime").print_stats(22)
        return 0
    # One warm-up call each (kernel compilation, allocator), then the timed calls, then one metered call.
    seconds = wall_seconds(track, device, warmup=1, repeats=args.repeats)
    with SyncWaitMeter() as track_wait:
        track_seconds_metered = wall_seconds(track, device)
    result = track()
    map_seconds = wall_seconds(map_once, device, warmup=1, repeats=args.repeats)
    with SyncWaitMeter() as map_wait:
        map_seconds_metered = wall_seconds(map_once, device)
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else "CPU"
    print(f"neds_slam iterations, room scene N = {args.n}, {args.width} x {args.height}, preset {args.config}, {name}")
    print(f"{'stage':>10} {'iterations':>10} {'ms/iter':>9} {'host busy ms/iter':>18}")
    err_cm = float((result.camera_from_world[:3, 3] - identity[:3, 3]).norm()) * 100
    rows = []
    for stage, iterations, wall, metered, wait in (
            ("tracking", config.tracking.iterations, seconds, track_seconds_metered, track_wait),
            ("mapping", config.mapping.iterations, map_seconds, map_seconds_metered, map_wait)):
        busy = (metered - wait.blocked) / iterations * 1e3
        print(f"{stage:>10} {iterations:>10} {wall / iterations * 1e3:>9.2f} {busy:>18.2f}")
        rows.append({"stage": stage, "n": args.n, "width": args.width, "height": args.height, "preset": args.config,
                     "iterations": iterations, "per_iteration_ms": wall / iterations * 1e3,
                     "host_busy_per_iteration_ms": busy})
    print("host busy: wall time of a second, metered run minus the time blocked in the renderer's host read")
    print(f"tracking converged to {err_cm:.3f} cm from the true pose (started at 1 cm)")
    rows[0]["tracking_error_cm"] = err_cm
    write_if_asked(args.record, "slam_iteration", rows, script=__file__, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
