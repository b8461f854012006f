"""How much compositing work a map costs per pixel, against the room scene of the render benchmarks.

    python benchmarks/map_stats.py RUN_FOLDER [--device cpu|cuda]

Renders a finished run's map (`map.pt`) from the middle and the last estimated pose, and the room scene
(benchmarks/room_scene.py) with as many Gaussians at the same camera, and prints per render: tile-Gaussian
intersections per pixel, records per 16 x 16 tile (mean, max), records each pixel walks up to its last
contributor (mean, 90th percentile), mean silhouette and the median screen radius. If a run's iterations
cost more than the benchmark's, this says whether its map is the reason.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wsplat  # noqa: E402
import wsplat.rasterize as rasterize  # noqa: E402
from wsplat.kernels.constants import TILE_SIZE  # noqa: E402
from neds_slam.evaluation.trajectory_io import read_tum  # noqa: E402
from neds_slam.gaussian_map import GaussianMap  # noqa: E402
from room_scene import room_gaussians  # noqa: E402


def _render_capturing(means, opacities, colors, radii, camera_from_world, K, width, height):
    """wsplat.render, also returning its Rasterization (the forward's buffers) for inspection."""
    captured = []
    forward = rasterize.Rasterization.forward

    def capture(self):
        captured.append(self)
        return forward(self)

    rasterize.Rasterization.forward = capture
    try:
        out = wsplat.render(means, opacities, colors, camera_from_world, K, width, height, radii=radii)
    finally:
        rasterize.Rasterization.forward = forward
    return out, captured[-1]


def work_row(label, means, opacities, colors, radii, camera_from_world, K, width, height) -> str:
    out, r = _render_capturing(means, opacities, colors, radii, camera_from_world, K, width, height)
    ranges = r.ranges.long().cpu()
    tile = int(TILE_SIZE)
    tiles_x = (width + tile - 1) // tile
    ys, xs = torch.meshgrid(torch.arange(height), torch.arange(width), indexing="ij")
    start = ranges[((ys // tile) * tiles_x + xs // tile).reshape(-1), 0]
    last = r.last_index.long().cpu().reshape(-1)  # index into the tile-sorted list, -1 where nothing reached
    walked = torch.where(last >= 0, last - start + 1, torch.zeros_like(last)).float()
    per_tile = (ranges[:, 1] - ranges[:, 0]).float()
    radii_px = out.radii_px[out.radii_px > 0].float()
    return (f"{label:>18} {means.shape[0]:>9} {r.num_intersections / (width * height):>9.2f} "
            f"{per_tile.mean():>9.1f} {per_tile.max():>8.0f} {walked.mean():>9.1f} {walked.quantile(0.9):>8.1f} "
            f"{float(out.alpha.mean()):>7.3f} {float(radii_px.median()) if radii_px.numel() else 0.0:>8.2f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="a finished run folder (map.pt, intrinsics.json, trajectory_est.txt)")
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    args = parser.parse_args(argv)
    for name in ("map.pt", "intrinsics.json", "trajectory_est.txt"):
        if not (args.run / name).is_file():
            parser.error(f"{args.run / name}: not found (is {args.run} a finished run folder?)")
    device = torch.device(args.device)
    gaussians = GaussianMap.load(args.run / "map.pt", device=device).render_tensors()
    intrinsics = json.loads((args.run / "intrinsics.json").read_text())
    width, height = intrinsics["width"], intrinsics["height"]
    K = torch.tensor([[intrinsics["fx"], 0, intrinsics["cx"]], [0, intrinsics["fy"], intrinsics["cy"]], [0, 0, 1]],
                     dtype=torch.float32, device=device)
    _, world_from_camera = read_tum(args.run / "trajectory_est.txt")
    print(f"{'render':>18} {'N':>9} {'isect/px':>9} {'rec/tile':>9} {'max':>8} {'walked/px':>9} {'p90':>8} "
          f"{'alpha':>7} {'r_px med':>8}")
    for label, index in (("map, middle pose", len(world_from_camera) // 2), ("map, last pose", -1)):
        pose = torch.tensor(np.linalg.inv(world_from_camera[index]), dtype=torch.float32, device=device)
        print(work_row(label, gaussians.means, gaussians.opacities, gaussians.colors, gaussians.radii, pose, K,
                       width, height))
    room = room_gaussians(gaussians.means.shape[0], focal=float(K[0, 0]), device=device)
    print(work_row("room scene", room["means"], room["opacities"], room["colors"], room["radii"],
                   torch.eye(4, device=device), K, width, height))
    return 0


if __name__ == "__main__":
    sys.exit(main())
