"""Fixtures of the dataset tests: small fixture folders written into tmp_path."""

from __future__ import annotations

from pathlib import Path

import pytest
from tests.neds_slam.datasets.dataset_fixtures import make_replica


@pytest.fixture
def replica_dir(tmp_path: Path) -> Path:
    """A 4-frame 16x12 Replica folder with SGS-SLAM style semantics."""
    return make_replica(tmp_path / "room0", semantics="semantic_ids")
