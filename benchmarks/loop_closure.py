"""What a loop closure costs once it is verified: the keyframe pose graph's optimisation (gtsam) and the map's
move (every Gaussian with its anchor keyframe).

    python benchmarks/loop_closure.py [--keyframes 250] [--gaussians 200000] [--repeats 5] [--record DIR]

The keyframes walk a circle of 2 m radius with a known drift of turn in the odometry (0.05 degrees per
keyframe), and one true loop edge joins the last to the first (`neds_slam.slam.back_end.loop_closure.
close_loop`); the map's Gaussians are anchored to keyframes at random (`move_gaussians`). Prints the median
milliseconds of each, and of both together, over the repeats after one untimed call (issue 37's target:
under 1 s for 250 keyframes on the CPU).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from neds_slam.configs import LoopClosureConfig  # noqa: E402
from neds_slam.slam.back_end.loop_closure import LoopEdge, close_loop, move_gaussians  # noqa: E402
from neds_slam.slam.map.gaussian_map import GaussianMap  # noqa: E402
from neds_slam.slam.view import View  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402
from toolkit.timing import measure  # noqa: E402

#: Extra turn per keyframe in the odometry (degrees): the drift the loop removes.
DRIFT_DEG = 0.05


def _turn(angle_rad: float, forward_m: float) -> np.ndarray:
    """[4, 4] a step forward along the camera's z, then a turn about its y axis."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    step = np.eye(4)
    step[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    step[2, 3] = -forward_m
    return step


def keyframe_loop(count: int, device: torch.device) -> tuple[list[View], LoopEdge]:
    """`count` keyframes (poses only: 2 x 2 images) around a circle with drifting odometry, and the true loop
    edge from the first to the last."""
    angle, forward = 2 * math.pi / count, 2 * 2.0 * math.sin(math.pi / count)
    true_step, tracked_step = _turn(angle, forward), _turn(angle + math.radians(DRIFT_DEG), forward)
    truth, tracked = [np.eye(4)], [np.eye(4)]
    for _ in range(count - 1):
        truth.append(true_step @ truth[-1])
        tracked.append(tracked_step @ tracked[-1])
    views = [View(frame_index=k, color=torch.zeros(2, 2, 3, device=device), depth=torch.ones(2, 2, device=device),
                  camera_from_world=torch.from_numpy(pose).float().to(device)) for k, pose in enumerate(tracked)]
    return views, LoopEdge(0, count - 1, truth[-1] @ np.linalg.inv(truth[0]), 100, 0.9, 0.001)


def anchored_map(gaussians: int, keyframes: int, device: torch.device) -> GaussianMap:
    """A map of `gaussians` random Gaussians, each anchored to one of the keyframes at random."""
    generator = torch.Generator().manual_seed(0)
    gmap = GaussianMap(device=device, capacity=gaussians, with_anchors=True)
    gmap.append(torch.randn(gaussians, 3, generator=generator), torch.full((gaussians,), 0.01),
                torch.full((gaussians,), 0.5), torch.rand(gaussians, 3, generator=generator),
                anchors=torch.randint(0, keyframes, (gaussians,), generator=generator))
    return gmap


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--keyframes", type=int, default=250)
    parser.add_argument("--gaussians", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--device", default="cpu", help="where the map and the poses live (the graph is on the CPU)")
    add_record_option(parser)
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    config = LoopClosureConfig()
    views, loop = keyframe_loop(args.keyframes, device)
    gmap = anchored_map(args.gaussians, args.keyframes, device)
    before = {v.frame_index: v.camera_from_world for v in views}
    after = close_loop(views, loop, config)
    drift_cm = 100 * float(torch.linalg.vector_norm(torch.linalg.inv(before[loop.new])[:3, 3]
                                                    - torch.linalg.inv(after[loop.new])[:3, 3]))
    graph = measure(lambda: close_loop(views, loop, config), device, warmup=1, repeats=args.repeats)
    move = measure(lambda: move_gaussians(gmap, before, after), device, warmup=1, repeats=args.repeats)
    both = measure(lambda: move_gaussians(gmap, before, close_loop(views, loop, config)), device, warmup=1,
                   repeats=args.repeats)
    moved = move_gaussians(gmap, before, after)
    rows = [{"case": "pose graph", "keyframes": args.keyframes, "gaussians": 0, **graph.row()},
            {"case": "map move", "keyframes": args.keyframes, "gaussians": moved, **move.row()},
            {"case": "both", "keyframes": args.keyframes, "gaussians": moved, **both.row()}]
    print(f"loop closure on {device}: {args.keyframes} keyframes (last one moved {drift_cm:.1f} cm by the loop), "
          f"{moved} Gaussians, median of {args.repeats}")
    print("| case | keyframes | Gaussians | median ms | min ms | max ms |")
    print("|---|---:|---:|---:|---:|---:|")
    for row in rows:
        print(f"| {row['case']} | {row['keyframes']} | {row['gaussians']} | {row['median_ms']:.1f} | "
              f"{row['min_ms']:.1f} | {row['max_ms']:.1f} |")
    write_if_asked(args.record, "loop_closure", rows, script=__file__, argv=argv,
                   notes=f"odometry drift {DRIFT_DEG} degrees per keyframe; loop moved the last keyframe {drift_cm:.1f} cm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
