"""Fixtures for the export tests: a small random map and a run folder written by hand."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.neds_slam.export.export_fixtures import INTRINSICS, make_map, small_trajectory, write_tum
from neds_slam.slam.map.gaussian_map import GaussianMap


@pytest.fixture
def small_map() -> GaussianMap:
    """64 Gaussians with labels and 4-dimensional features."""
    return make_map(64, feature_dim=4, labels=True)



@pytest.fixture
def run_dir(tmp_path: Path, small_map: GaussianMap) -> Path:
    """A run folder with map.pt, intrinsics.json and est/gt TUM trajectories of 3 frames."""
    root = tmp_path / "run"
    root.mkdir()
    small_map.save(root / "map.pt")
    (root / "intrinsics.json").write_text(json.dumps(INTRINSICS))
    poses = small_trajectory(3)
    write_tum(root / "trajectory_est.txt", poses, np.array([0.0, 0.1, 0.2]))
    write_tum(root / "trajectory_gt.txt", poses, np.array([0.0, 0.1, 0.2]))
    return root
