"""A tiny synthetic room shared by the semantics tests (labels, instance maps, simulated features)."""

import pytest

from neds_slam import datasets
from neds_slam.configs import load_config
from neds_slam.datasets.synthetic import write_synthetic_scene


@pytest.fixture(scope="package")
def tiny_scene(tmp_path_factory):
    """A 6-frame 48x36 synthetic room."""
    return write_synthetic_scene(tmp_path_factory.mktemp("semantic_scene"), frames=6, width=48, height=36, seed=0)


@pytest.fixture()
def tiny_dataset(tiny_scene):
    """The tiny room opened with the synthetic preset's dataset section."""
    return datasets.open(tiny_scene, load_config("synthetic").dataset)
