"""benchmarks/loop_closure.py on a tiny CPU case: the loop really moves the drifted keyframes and their
Gaussians, and each timing it prints is measured and recorded."""

import loop_closure  # benchmarks/loop_closure.py (conftest puts benchmarks/ on sys.path)
import numpy as np
import pytest
import torch
from neds_slam.configs import LoopClosureConfig
from toolkit.results import read_record

pytest.importorskip("gtsam")


def test_graph_and_map_move_are_timed_and_recorded(tmp_path, capsys):
    """20 keyframes and 500 Gaussians: three rows (pose graph, map move, both) with positive times, every
    Gaussian moved but those of the fixed first keyframe (the loop corrects all the others), and the printed
    table says so."""
    staying = int((loop_closure.anchored_map(500, 20, torch.device("cpu")).anchors == 0).sum())
    moving = 500 - staying
    assert 0 < staying < 100
    assert loop_closure.main(["--keyframes", "20", "--gaussians", "500", "--repeats", "2",
                              "--record", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"| map move | 20 | {moving} |" in out
    (path,) = tmp_path.glob("*_cpu_loop_closure.json")
    rows = read_record(path)["rows"]
    assert [row["case"] for row in rows] == ["pose graph", "map move", "both"]
    assert all(row["median_ms"] > 0 and row["repeats"] == 2 for row in rows)
    assert [row["gaussians"] for row in rows] == [0, moving, moving]


def test_the_loop_corrects_the_drift_it_is_timed_on():
    """The benchmark's loop is a real correction: closing it moves the last keyframe by centimetres, back to
    the end of the true circle (its start pose)."""
    views, loop = loop_closure.keyframe_loop(50, torch.device("cpu"))
    after = loop_closure.close_loop(views, loop, LoopClosureConfig())
    last_before = views[-1].camera_from_world.double().numpy()
    last_after = after[loop.new].double().numpy()
    measured_end = loop.new_from_old @ views[0].camera_from_world.double().numpy()
    assert np.linalg.norm(np.linalg.inv(last_before)[:3, 3] - np.linalg.inv(measured_end)[:3, 3]) > 0.01
    assert np.linalg.norm(np.linalg.inv(last_after)[:3, 3] - np.linalg.inv(measured_end)[:3, 3]) < 0.002
