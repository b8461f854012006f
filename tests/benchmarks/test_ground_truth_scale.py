"""benchmarks/ground_truth_scale.py against a hand-made pair: a wall the camera approaches."""

import importlib.util
from pathlib import Path

import numpy as np

_SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "ground_truth_scale.py"
_spec = importlib.util.spec_from_file_location("ground_truth_scale", _SCRIPT)
ground_truth_scale = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ground_truth_scale)

K = np.array([[60.0, 0.0, 39.5], [0.0, 60.0, 29.5], [0.0, 0.0, 1.0]])


def _best_scale(ground_truth_step_m: float, true_step_m: float) -> float:
    """The scale found for a camera that moved true_step_m straight towards a wall 2 m away (facing it:
    every pixel sees it at one depth, before and after) when the ground truth says it moved
    ground_truth_step_m."""
    depth_i = np.full((60, 80), 2.0)
    depth_j = depth_i - true_step_m
    j_from_i = np.eye(4)
    j_from_i[2, 3] = -ground_truth_step_m
    points = ground_truth_scale.back_project(depth_i, K)
    scores = [ground_truth_scale.residual(points, depth_j, K, j_from_i, s) for s in ground_truth_scale.SCALES]
    return float(ground_truth_scale.SCALES[int(np.nanargmin(scores))])


def test_agreeing_ground_truth_has_scale_one_and_a_longer_one_its_ratio():
    """Scale 1 where the ground truth's step is the depth's, and 1.05 where it is 5 % longer."""
    assert abs(_best_scale(0.2, 0.2) - 1.0) < 1e-9
    assert abs(_best_scale(0.21, 0.2) - 1.05) < 0.006


def test_main_finds_scale_one_on_the_synthetic_room(tmp_path, capsys):
    """The synthetic room's depth is rendered from its own ground truth: the median best scale over its
    pairs is 1 (quartiles within half a percent), and the record carries what it printed."""
    from tests.benchmarks.rooms import tiny_room
    from toolkit.results import read_record

    assert ground_truth_scale.main([str(tiny_room(24, 160, 120)), "--downscale", "1", "--every", "3",
                                    "--record", str(tmp_path)]) == 0
    assert "best scale median 1.000" in capsys.readouterr().out
    (path,) = tmp_path.glob("*_cpu_ground_truth_scale.json")
    (row,) = read_record(path)["rows"]
    assert row["pairs"] >= 5 and row["scale_median"] == 1.0
    assert 0.99 <= row["scale_q1"] <= row["scale_q3"] <= 1.01
