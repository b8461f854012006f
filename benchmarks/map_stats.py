"""How much compositing work a map costs per pixel, against the room scene of the render benchmarks.

    python benchmarks/map_stats.py RUN_FOLDER [--device cpu|cuda]

Renders a finished run's map (`map.pt`) from the middle and the last estimated pose, and the room scene
(benchmarks/toolkit/scenes.py) with as many Gaussians at the same camera, and prints per render: tile-Gaussian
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
from neds_slam.slam.map.gaussian_map import GaussianMap  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402
from toolkit.scenes import room_gaussians  # noqa: E402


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


def work_row(label, means, opacities, colors, radii, camera_from_world, K, width, height) -> dict:
    """The compositing work of one render: intersections, records per tile, records walked per pixel."""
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
    return {"render": label, "n": int(means.shape[0]), "intersections_per_px": r.num_intersections / (width * height),
            "records_per_tile_mean": float(per_tile.mean()), "records_per_tile_max": float(per_tile.max()),
            "walked_per_px_mean": float(walked.mean()), "walked_per_px_p90": float(walked.quantile(0.9)),
            "alpha_mean": float(out.alpha.mean()),
            "radius_px_median": float(radii_px.median()) if radii_px.numel() else 0.0}


def format_row(row: dict) -> str:
    """One line of the printed table."""
    return (f"{row['render']:>18} {row['n']:>9} {row['intersections_per_px']:>9.2f} "
            f"{row['records_per_tile_mean']:>9.1f} {row['records_per_tile_max']:>8.0f} {row['walked_per_px_mean']:>9.1f} "
            f"{row['walked_per_px_p90']:>8.1f} {row['alpha_mean']:>7.3f} {row['radius_px_median']:>8.2f}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path, help="a finished run folder (map.pt, intrinsics.json, trajectory_est.txt)")
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    add_record_option(parser)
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
    rows = []
    for label, index in (("map, middle pose", len(world_from_camera) // 2), ("map, last pose", -1)):
        pose = torch.tensor(np.linalg.inv(world_from_camera[index]), dtype=torch.float32, device=device)
        rows.append(work_row(label, gaussians.means, gaussians.opacities, gaussians.colors, gaussians.radii, pose, K,
                             width, height))
        print(format_row(rows[-1]))
    room = room_gaussians(gaussians.means.shape[0], focal=float(K[0, 0]), device=device)
    rows.append(work_row("room scene", room["means"], room["opacities"], room["colors"], room["radii"],
                         torch.eye(4, device=device), K, width, height))
    print(format_row(rows[-1]))
    write_if_asked(args.record, "map_stats", rows, script=__file__, argv=argv, notes=f"run folder {args.run}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
