"""ATE of a run still in progress (or cut short), from its checkpoint: the frames tracked so far against the
ground truth, rigidly aligned over just those frames, so runs can be compared over the same first frames.

    python benchmarks/checkpoint_ate.py RUN_DIR [--first N ...]

RUN_DIR holds config.yaml (the run's resolved config, naming the dataset's options) and checkpoint.pt; the
dataset folder is read from the checkpoint. Prints a table of ATE RMSE and mean over the first N frames
for each N asked (and over all the frames done).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from neds_slam import datasets  # noqa: E402
from neds_slam.configs import load_config  # noqa: E402
from neds_slam.evaluation.trajectory import ate  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run_dir", type=Path)
    parser.add_argument("--first", type=int, nargs="*", default=[], help="frame counts to measure over")
    add_record_option(parser)
    args = parser.parse_args(argv)
    state = torch.load(args.run_dir / "checkpoint.pt", weights_only=False, map_location="cpu")
    config = load_config(args.run_dir / "config.yaml")
    dataset = datasets.open(state["dataset"]["root"], config.dataset)
    slam = state["slam"]
    camera_from_world = slam["poses"].double().numpy()
    positions = list(slam["positions"])
    gt = dataset.gt_world_from_camera()[positions]
    est = np.linalg.inv(camera_from_world)
    done = len(positions)
    print(f"{args.run_dir}: {done} frames tracked (checkpoint; next position {state['next_position']})")
    print("| first frames | ATE RMSE cm | ATE mean cm (centres) |")
    print("|---:|---:|---:|")
    rows = []
    for n in sorted({*[n for n in args.first if n <= done], done}):
        keep = np.isfinite(est[:n]).all(axis=(1, 2)) & np.isfinite(gt[:n]).all(axis=(1, 2))
        result = ate(est[:n][keep], gt[:n][keep])
        rows.append({"first_frames": n, "ate_rmse_cm": result.rmse_cm, "ate_centre_mean_cm": result.centre_mean_cm})
        print(f"| {n} | {result.rmse_cm:.2f} | {result.centre_mean_cm:.2f} |")
    write_if_asked(args.record, "checkpoint_ate", rows, script=__file__, argv=argv, notes=f"run folder {args.run_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
