"""TUM-format trajectory files: round trip, exact line format and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from neds_slam.datasets import DatasetError
from neds_slam.datasets.synthetic import camera_trajectory
from neds_slam.evaluation.trajectory_io import read_tum, write_tum


def test_round_trip(tmp_path: Path):
    """write_tum then read_tum gives back the timestamps and poses (to the 1e-9 written precision)."""
    poses = camera_trajectory(25, seed=4)
    times = 1000.0 + np.arange(25) / 30.0
    write_tum(tmp_path / "traj.txt", times, poses)
    times_back, poses_back = read_tum(tmp_path / "traj.txt")
    np.testing.assert_allclose(times_back, times, atol=1e-6)
    np.testing.assert_allclose(poses_back, poses, atol=1e-8)


def test_line_format(tmp_path: Path):
    """A pose at (1, 2, 3) turned 90 degrees about z is written as 'tx ty tz qx qy qz qw' = 1 2 3 0 0 s s."""
    pose = np.eye(4)
    pose[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    pose[:3, 3] = [1, 2, 3]
    write_tum(tmp_path / "t.txt", np.array([0.5]), pose[None])
    values = [float(v) for v in (tmp_path / "t.txt").read_text().splitlines()[1].split()]
    s = np.sqrt(0.5)
    np.testing.assert_allclose(values, [0.5, 1, 2, 3, 0, 0, s, s], atol=1e-9)


def test_bad_inputs(tmp_path: Path):
    """Wrong shapes on writing and a malformed line on reading are errors."""
    with pytest.raises(ValueError, match="world_from_camera must be"):
        write_tum(tmp_path / "t.txt", np.zeros(2), np.zeros((3, 4, 4)))
    (tmp_path / "bad.txt").write_text("0 1 2 3 0 0 0 1\n1 1 2 3 0 0 0\n")
    with pytest.raises(DatasetError, match="bad.txt: line 2"):
        read_tum(tmp_path / "bad.txt")
    with pytest.raises(FileNotFoundError):
        read_tum(tmp_path / "missing.txt")
