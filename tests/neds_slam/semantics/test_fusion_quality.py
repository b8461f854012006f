"""The semantic map's quality on a small synthetic room, end to end (SLAM with semantics on the CPU, about
75 s a run): every class survives in 3-d codes with the GT head, and the map fuses view-inconsistent heads
of two independent noise models into labels better than the head's own (issue 27's target, +0.10). The
inputs are simulations (the room's features, the heads); `benchmarks/semantic_quality.py` runs the same
checks and prints them (docs/semantics.md, "Fusing noisy labels")."""

from __future__ import annotations

import pytest

from neds_slam import datasets
from neds_slam.run import pipeline
from neds_slam.configs import load_config
from neds_slam.datasets.synthetic import write_synthetic_scene
from neds_slam.semantics.simulated_predictions import CellNoise, write_cell_noise_predictions

WIDTH, HEIGHT, FRAMES = 120, 90, 24
QUICK = {"tracking": {"iterations": 15}, "mapping": {"iterations": 15, "final_iterations": 60},
         "run": {"eval_stride": 3, "warmup": False, "progress": False}}


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    """A 24-frame 120 x 90 synthetic room with the cell model's head written as semantic_pred/."""
    root = write_synthetic_scene(tmp_path_factory.mktemp("quality_room"), frames=FRAMES, width=WIDTH, height=HEIGHT, seed=0)
    opened = datasets.open(root, load_config("synthetic").dataset)
    write_cell_noise_predictions(opened, CellNoise(), opened.num_classes)
    return root


def _run(room, tmp_path, semantics: dict) -> dict:
    config = load_config("synthetic", overrides={**QUICK, "semantics": semantics})
    return pipeline.run(datasets.open(room, config.dataset), config, tmp_path / "run", device="cpu")


def test_every_class_survives_in_three_dimensional_codes(room, tmp_path):
    """GT head, simulated features, 3-d codes (the paper's method): no class of the evaluated frames is lost
    (each IoU >= 0.5) and the mIoU is >= 0.9. At this size efc50ec's MLP decoder passes too (0.953); it lost
    the bookshelf on the Quick start's 240 x 180 room (0.875), too slow a run for CI, where the defaults
    give 0.980."""
    metrics = _run(room, tmp_path, {"head": "gt"})
    per_class = metrics["miou_per_class"]
    assert min(per_class.values()) >= 0.5, per_class
    assert metrics["miou"] >= 0.9, per_class


@pytest.mark.parametrize("head", ["noisy", "pred"])
def test_map_fuses_view_inconsistent_labels_beyond_the_head(room, tmp_path, head):
    """A head whose errors change from view to view (the object/disc/boundary model, and the independent
    cell model read from semantic_pred/), with no semantic features (only the map fuses the views): the
    map's mIoU is at least the head's pooled mIoU + 0.10. Measured: noisy 0.677 over 0.469, cells 0.764
    over 0.435; efc50ec's MLP and cross-entropy gave 0.440 (below the noisy head) and 0.590."""
    metrics = _run(room, tmp_path, {"head": head, "features": "none"})
    assert metrics["miou"] >= metrics["miou_head"] + 0.10, (metrics["miou"], metrics["miou_head"])
