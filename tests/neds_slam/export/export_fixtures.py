"""Helpers for the export tests: a small random map, a trajectory, TUM lines written by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from neds_slam.slam.map.gaussian_map import GaussianMap


def make_map(n: int = 64, *, feature_dim: int = 0, labels: bool = False, seed: int = 0) -> GaussianMap:
    """A map of `n` Gaussians in front of an identity camera (z in [1.5, 3.5] m)."""
    g = torch.Generator().manual_seed(seed)
    means = torch.rand((n, 3), generator=g) * torch.tensor([2.0, 1.5, 2.0]) - torch.tensor([1.0, 0.75, -1.5])
    radii = 0.02 + 0.08 * torch.rand(n, generator=g)
    opacities = 0.05 + 0.9 * torch.rand(n, generator=g)
    colors = torch.rand((n, 3), generator=g)
    features = torch.randn((n, feature_dim), generator=g) if feature_dim else None
    label_ids = torch.randint(0, 5, (n,), generator=g) if labels else None
    return GaussianMap.from_tensors(means, radii, opacities, colors, features=features, labels=label_ids)


INTRINSICS = {"width": 40, "height": 30, "fx": 35.0, "fy": 36.0, "cx": 19.5, "cy": 14.5}


def write_tum(path: Path, world_from_camera: np.ndarray, timestamps: np.ndarray) -> None:
    """Write TUM lines `t tx ty tz qx qy qz qw` by hand (independent of any TUM writer in the package)."""
    lines = []
    for t, pose in zip(timestamps, world_from_camera):
        r = pose[:3, :3]
        w = np.sqrt(max(1.0 + np.trace(r), 1e-12)) / 2.0
        x = (r[2, 1] - r[1, 2]) / (4 * w)
        y = (r[0, 2] - r[2, 0]) / (4 * w)
        z = (r[1, 0] - r[0, 1]) / (4 * w)
        tx, ty, tz = pose[:3, 3]
        lines.append(f"{t:.6f} {tx:.9f} {ty:.9f} {tz:.9f} {x:.9f} {y:.9f} {z:.9f} {w:.9f}")
    path.write_text("# timestamp tx ty tz qx qy qz qw\n" + "\n".join(lines) + "\n")


def small_trajectory(frames: int = 3) -> np.ndarray:
    """[F, 4, 4] world_from_camera: a camera sliding along x and turning slightly about y."""
    poses = np.tile(np.eye(4), (frames, 1, 1))
    for i in range(frames):
        angle = 0.05 * i
        poses[i, :3, :3] = [[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]]
        poses[i, :3, 3] = [0.1 * i, 0.0, 0.0]
    return poses


def one_line_error(capsys, *names: str) -> str:
    """The command's stderr as its one `neds-slam: error: ...` line, which names every one of `names`."""
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("neds-slam: error: "), err
    for name in names:
        assert name in lines[0], (name, lines[0])
    return lines[0]
