"""Whether a dataset's ground-truth trajectory and its depth images agree in scale, without any SLAM.

    python benchmarks/ground_truth_scale.py DATA [--downscale 2] [--gaps 6 10] [--every 6] [--min-motion 0.05]

For pairs of frames (i, i + gap) that moved at least --min-motion metres, frame i's depth points are moved
into frame j by the ground truth's relative pose with its translation divided by s, projected, and compared
with frame j's depth where they land (mean truncated |z difference| over points within 5 cm). The s with the
smallest residual, over a grid from 0.94 to 1.08, is that pair's scale: 1 when the two agree, above 1 when
the ground truth moves further than the depth says. Prints the median and quartiles over the pairs.
A trajectory estimated from the depth that is shorter than the ground truth by more than this is the
estimator's own.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from neds_slam import datasets  # noqa: E402
from neds_slam.datasets import DatasetConfig  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402

SCALES = np.linspace(0.94, 1.08, 29)
#: Depth differences beyond this (metres) are occlusions or other surfaces, not misalignment.
MATCH_M = 0.05


def back_project(depth_m: np.ndarray, K: np.ndarray) -> np.ndarray:
    """[M, 3] camera-frame points of the valid pixels of depth [H, W] (metres)."""
    v, u = np.nonzero(depth_m > 0)
    z = depth_m[v, u]
    return np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=1)


def residual(points_i: np.ndarray, depth_j: np.ndarray, K: np.ndarray, j_from_i: np.ndarray, scale: float) -> float:
    """Mean truncated depth difference of points_i [M, 3] moved by j_from_i [4, 4] (translation / scale)
    against depth_j where they project; nan with fewer than 1000 matches."""
    moved = points_i @ j_from_i[:3, :3].T + j_from_i[:3, 3] / scale
    z = moved[:, 2]
    front = z > 0.1
    moved, z = moved[front], z[front]
    u = np.round(moved[:, 0] / z * K[0, 0] + K[0, 2]).astype(int)
    v = np.round(moved[:, 1] / z * K[1, 1] + K[1, 2]).astype(int)
    height, width = depth_j.shape
    inside = (u >= 0) & (u < width) & (v >= 0) & (v < height)
    measured = depth_j[v[inside], u[inside]]
    difference = np.abs(measured - z[inside])
    good = (measured > 0) & (difference < MATCH_M)
    return float(difference[good].mean()) if good.sum() >= 1000 else float("nan")


def pair_scales(dataset, gaps: list[int], every: int, min_motion_m: float) -> list[float]:
    """The best scale of every pair (i, i + gap), i a multiple of `every`, that moved at least min_motion_m."""
    gt = dataset.gt_world_from_camera()
    K = np.asarray(dataset.K, dtype=np.float64)
    found = []
    for i in range(0, len(dataset), every):
        for gap in gaps:
            j = i + gap
            if j >= len(dataset):
                continue
            j_from_i = np.linalg.inv(gt[j]) @ gt[i]
            if np.linalg.norm(j_from_i[:3, 3]) < min_motion_m:
                continue
            points = back_project(dataset[i].depth, K)
            depth_j = dataset[j].depth
            scores = np.array([residual(points, depth_j, K, j_from_i, s) for s in SCALES])
            if not np.isnan(scores).all():
                found.append(float(SCALES[np.nanargmin(scores)]))
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path)
    parser.add_argument("--downscale", type=float, default=2.0)
    parser.add_argument("--gaps", type=int, nargs="+", default=[6, 10])
    parser.add_argument("--every", type=int, default=6)
    parser.add_argument("--min-motion", type=float, default=0.05, help="metres")
    add_record_option(parser)
    args = parser.parse_args(argv)
    dataset = datasets.open(args.data, DatasetConfig(downscale=args.downscale))
    scales = np.array(pair_scales(dataset, args.gaps, args.every, args.min_motion))
    if len(scales) == 0:
        raise SystemExit(f"{args.data}: no pair of frames moved {args.min_motion} m with enough overlap")
    q1, median, q3 = np.percentile(scales, [25, 50, 75])
    print(f"{args.data}: {len(scales)} pairs; best scale median {median:.3f} (quartiles {q1:.3f} - {q3:.3f}), "
          f"mean {scales.mean():.3f}")
    write_if_asked(args.record, "ground_truth_scale",
                   [{"data": str(args.data), "pairs": len(scales), "scale_median": float(median), "scale_q1": float(q1),
                     "scale_q3": float(q3), "scale_mean": float(scales.mean())}], script=__file__, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
