"""Layout recognition by neds_slam.datasets.open, forcing a layout, and the config checks."""

from __future__ import annotations

from pathlib import Path

import pytest
from tests.neds_slam.datasets.dataset_fixtures import make_own, make_replica, make_scannet, make_tum

import neds_slam.datasets as datasets
from neds_slam.datasets import DatasetConfig, DatasetError, DatasetFileNotFoundError


def test_recognises_each_layout(tmp_path: Path):
    """Each fixture folder is opened by the loader of its layout."""
    assert datasets.open(make_replica(tmp_path / "replica")).layout == "replica"
    assert datasets.open(make_tum(tmp_path / "fr1_xyz")).layout == "tum"
    assert datasets.open(make_scannet(tmp_path / "scene")).layout == "scannet"
    assert datasets.open(make_own(tmp_path / "own")).layout == "own"


def test_synthetic_recognised_by_classes_json(tmp_path: Path):
    """A Replica layout with camera.yaml and classes.json is the synthetic scene, with its class count."""
    root = make_replica(tmp_path / "synth")
    (root / "classes.json").write_text('{"0": "void", "1": "floor", "7": "lamp"}')
    ds = datasets.open(root)
    assert ds.layout == "synthetic" and ds.num_classes == 8


def test_forced_type(tmp_path: Path):
    """config.type forces a loader, which then reports what its layout lacks."""
    root = make_replica(tmp_path / "replica")
    with pytest.raises(FileNotFoundError, match="rgb.txt"):
        datasets.open(root, DatasetConfig(type="tum"))


def test_unrecognised_folder(tmp_path: Path):
    """A folder of no known layout says what was expected."""
    (tmp_path / "junk").mkdir()
    with pytest.raises(DatasetError, match="unrecognised dataset layout"):
        datasets.open(tmp_path / "junk")


def test_missing_folder(tmp_path: Path):
    """A missing dataset folder is a FileNotFoundError naming it."""
    with pytest.raises(DatasetFileNotFoundError, match="nowhere"):
        datasets.open(tmp_path / "nowhere")


@pytest.mark.parametrize(
    "kwargs",
    [{"type": "kitti"}, {"stride": 0}, {"start": -1}, {"start": 5, "stop": 5}, {"downscale": 0.5}, {"fx": -1.0}, {"depth_scale": 0.0}],
)
def test_invalid_config(kwargs: dict):
    """Impossible config values are ValueErrors when the config is built."""
    with pytest.raises(ValueError):
        DatasetConfig(**kwargs)


def test_range_beyond_sequence(tmp_path: Path):
    """A start beyond the last frame selects nothing and is an error, not an empty dataset."""
    with pytest.raises(DatasetError, match="selects none"):
        datasets.open(make_replica(tmp_path / "r"), DatasetConfig(start=10))
