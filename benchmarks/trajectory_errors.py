"""Where a run's trajectory error comes from: rigid against similarity alignment, relative pose errors over
a few frame gaps, and, for two or more runs of the same frames, how alike their error vectors are.

    python benchmarks/trajectory_errors.py RUN_DIR [RUN_DIR ...] [--gaps 1 15 60]

Each RUN_DIR holds trajectory_est.txt and trajectory_gt.txt (TUM format, world_from_camera). Prints a table:
the ATE RMSE under a rigid alignment (the one metrics.json reports) and under a similarity alignment (with
its scale: above 1, the estimate is smaller than the ground truth), the RMSE of the relative translation
error over each gap (drift per gap, independent of the alignment), the frame of the largest error, and the
correlation of each run's aligned error vectors with the first run's. Two trackers whose errors correlate
near 1 share their error: it comes from what they have in common (the sensor, its model, the map, the
ground truth), not from either tracker.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from neds_slam.evaluation.trajectory_io import read_tum  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402


def similarity_alignment(source: np.ndarray, target: np.ndarray, with_scale: bool) -> tuple[float, np.ndarray, np.ndarray]:
    """Umeyama's (scale, R [3, 3], t [3]) minimising |scale R source + t - target| over points [N, 3]."""
    source_mean, target_mean = source.mean(axis=0), target.mean(axis=0)
    source_centred, target_centred = source - source_mean, target - target_mean
    u, singular, vt = np.linalg.svd(target_centred.T @ source_centred / len(source))
    sign = np.eye(3)
    if np.linalg.det(u @ vt) < 0:
        sign[2, 2] = -1.0
    rotation = u @ sign @ vt
    scale = float((singular * np.diag(sign)).sum() / source_centred.var(axis=0).sum()) if with_scale else 1.0
    return scale, rotation, target_mean - scale * rotation @ source_mean


def aligned_errors(est: np.ndarray, gt: np.ndarray, with_scale: bool) -> tuple[float, np.ndarray]:
    """(scale, [N, 3] error vectors in metres) of the camera centres of est and gt [N, 4, 4] after alignment."""
    scale, rotation, translation = similarity_alignment(est[:, :3, 3], gt[:, :3, 3], with_scale)
    return scale, (scale * est[:, :3, 3] @ rotation.T + translation) - gt[:, :3, 3]


def relative_translation_rmse(est: np.ndarray, gt: np.ndarray, gap: int) -> float:
    """RMSE in metres of the translation of (gt_i^-1 gt_i+gap)^-1 (est_i^-1 est_i+gap) over all i."""
    if gap >= len(est):
        return float("nan")
    est_rel = np.linalg.inv(est[:-gap]) @ est[gap:]
    gt_rel = np.linalg.inv(gt[:-gap]) @ gt[gap:]
    residual = np.linalg.inv(gt_rel) @ est_rel
    return float(np.sqrt((np.linalg.norm(residual[:, :3, 3], axis=1) ** 2).mean()))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--gaps", type=int, nargs="+", default=[1, 15, 60], help="frame gaps of the relative errors")
    add_record_option(parser)
    args = parser.parse_args(argv)
    rows = []
    first_errors = None
    header = ["run", "ATE rigid cm", "ATE similarity cm", "scale"] + [f"RPE {g} cm" for g in args.gaps] + \
             ["largest cm (frame)", "error correlation with the first"]
    print("| " + " | ".join(header) + " |")
    print("|---|" + "---:|" * (len(header) - 1))
    for run in args.runs:
        est = read_tum(run / "trajectory_est.txt")[1]
        gt = read_tum(run / "trajectory_gt.txt")[1]
        _, rigid = aligned_errors(est, gt, with_scale=False)
        scale, similar = aligned_errors(est, gt, with_scale=True)
        distances = np.linalg.norm(rigid, axis=1)
        if first_errors is None:
            first_errors = rigid
        correlation = (float(np.corrcoef(first_errors.ravel(), rigid.ravel())[0, 1])
                       if first_errors.shape == rigid.shape else float("nan"))
        cells = [str(run), f"{100 * np.sqrt((distances ** 2).mean()):.3f}",
                 f"{100 * np.sqrt((np.linalg.norm(similar, axis=1) ** 2).mean()):.3f}", f"{scale:.4f}"]
        cells += [f"{100 * relative_translation_rmse(est, gt, gap):.3f}" for gap in args.gaps]
        cells += [f"{100 * distances.max():.2f} ({int(distances.argmax())})", f"{correlation:.4f}"]
        print("| " + " | ".join(cells) + " |")
        row = {"run": str(run), "ate_rigid_cm": 100 * float(np.sqrt((distances ** 2).mean())),
               "ate_similarity_cm": 100 * float(np.sqrt((np.linalg.norm(similar, axis=1) ** 2).mean())), "scale": scale}
        row.update({f"rpe_{gap}_cm": _finite_or_none(100 * relative_translation_rmse(est, gt, gap)) for gap in args.gaps})
        row.update({"largest_cm": 100 * float(distances.max()), "largest_frame": int(distances.argmax()),
                    "error_correlation_with_first": _finite_or_none(correlation)})
        rows.append(row)
    write_if_asked(args.record, "trajectory_errors", rows, script=__file__, argv=argv)
    return 0


def _finite_or_none(value: float) -> float | None:
    """value, or None (null in a record) where it is not a number (a gap longer than the run, one frame)."""
    return value if np.isfinite(value) else None


if __name__ == "__main__":
    sys.exit(main())
