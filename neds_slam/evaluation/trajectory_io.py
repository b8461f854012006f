"""Trajectories in the TUM RGB-D format ("timestamp tx ty tz qx qy qz qw" per line), as `evo` reads them.

Each line is a world_from_camera pose: the camera centre in world coordinates and the rotation of the
camera axes (OpenCV: x right, y down, z forward) into the world, quaternion in TUM's x, y, z, w order.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from neds_slam.datasets.errors import DatasetFileNotFoundError
from neds_slam.datasets.poses import quat_xyzw_from_rotation
from neds_slam.datasets.tum import read_tum_groundtruth


def write_tum(path: str | Path, timestamps: np.ndarray, world_from_camera: np.ndarray) -> None:
    """Write a trajectory in TUM format.

    Args:
        path: Destination text file.
        timestamps: float [N] seconds.
        world_from_camera: float [N, 4, 4] rigid camera poses (OpenCV camera axes), world metres.
    """
    timestamps = np.asarray(timestamps, dtype=np.float64)
    poses = np.asarray(world_from_camera, dtype=np.float64)
    if timestamps.ndim != 1:
        raise ValueError(f"timestamps must be [N], got shape {timestamps.shape}")
    if poses.shape != (len(timestamps), 4, 4):
        raise ValueError(f"world_from_camera must be [{len(timestamps)}, 4, 4], got shape {poses.shape}")
    if not np.all(np.isfinite(poses)) or not np.all(np.isfinite(timestamps)):
        raise ValueError("timestamps and world_from_camera must be finite")
    quats = quat_xyzw_from_rotation(poses[:, :3, :3])
    rows = np.concatenate([timestamps[:, None], poses[:, :3, 3], quats], axis=1)
    lines = ["# timestamp tx ty tz qx qy qz qw (world_from_camera, OpenCV camera axes, metres)"]
    lines += [f"{r[0]:.6f} " + " ".join(f"{v:.9f}" for v in r[1:]) for r in rows]
    Path(path).write_text("\n".join(lines) + "\n")


def read_tum(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a TUM-format trajectory.

    Args:
        path: Text file with "timestamp tx ty tz qx qy qz qw" lines ('#' comments allowed).

    Returns:
        (timestamps float64 [N] seconds, world_from_camera float64 [N, 4, 4]).

    Raises:
        DatasetError: A malformed line (named), non-finite or non-rigid pose, or decreasing timestamps.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetFileNotFoundError(path, "trajectory file not found")
    return read_tum_groundtruth(path)
