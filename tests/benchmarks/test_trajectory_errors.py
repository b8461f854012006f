"""benchmarks/trajectory_errors.py: the similarity alignment and relative errors against hand-made trajectories."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "trajectory_errors.py"
_spec = importlib.util.spec_from_file_location("trajectory_errors", _SCRIPT)
trajectory_errors = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(trajectory_errors)


def _poses(centres: np.ndarray) -> np.ndarray:
    poses = np.tile(np.eye(4), (len(centres), 1, 1))
    poses[:, :3, 3] = centres
    return poses


def _turn_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_a_shrunk_turned_moved_copy_aligns_exactly_with_its_scale():
    """A trajectory 3 % smaller, turned 30 degrees and moved: the similarity alignment finds scale 1.03
    and leaves no error, the rigid one leaves the size difference."""
    rng = np.random.default_rng(0)
    gt = rng.normal(size=(40, 3))
    est = (gt @ _turn_z(np.radians(30)).T) / 1.03 + np.array([1.0, -2.0, 0.5])
    scale, errors = trajectory_errors.aligned_errors(_poses(est), _poses(gt), with_scale=True)
    assert abs(scale - 1.03) < 1e-9 and np.abs(errors).max() < 1e-9
    _, rigid = trajectory_errors.aligned_errors(_poses(est), _poses(gt), with_scale=False)
    assert np.linalg.norm(rigid, axis=1).max() > 0.01


def test_relative_error_of_a_constant_offset_is_zero_and_of_a_drift_its_rate():
    """A constant offset has no relative error; a drift of 1 cm per frame along x has 1 cm over one frame
    and 5 cm over five."""
    gt = np.stack([np.arange(20.0), np.zeros(20), np.zeros(20)], axis=1) * 0.1
    offset = gt + np.array([0.3, 0.0, 0.0])
    assert trajectory_errors.relative_translation_rmse(_poses(offset), _poses(gt), 1) < 1e-12
    drift = gt + np.stack([np.arange(20.0) * 0.01, np.zeros(20), np.zeros(20)], axis=1)
    assert abs(trajectory_errors.relative_translation_rmse(_poses(drift), _poses(gt), 1) - 0.01) < 1e-12
    assert abs(trajectory_errors.relative_translation_rmse(_poses(drift), _poses(gt), 5) - 0.05) < 1e-12


def test_relative_error_ignores_a_rigid_change_of_world_even_while_the_camera_turns():
    """A turning, moving camera and the same trajectory in another world frame (turned 40 degrees and
    moved): relative motions in the camera's frame are the same, so the error is 0 at every gap; relative
    motions taken in the world frame (the wrong order) would differ."""
    count = 25
    gt = np.tile(np.eye(4), (count, 1, 1))
    for i in range(count):
        gt[i, :3, :3] = _turn_z(0.1 * i)
        gt[i, :3, 3] = [0.05 * i, 0.02 * i * i / count, 0.3]
    world_change = np.eye(4)
    world_change[:3, :3] = _turn_z(np.radians(40))
    world_change[:3, 3] = [1.0, 2.0, -0.5]
    est = world_change @ gt
    for gap in (1, 4, 10):
        assert trajectory_errors.relative_translation_rmse(est, gt, gap) < 1e-12
    wrong_order = np.linalg.norm((est[4:] @ np.linalg.inv(est[:-4]) - gt[4:] @ np.linalg.inv(gt[:-4]))[:, :3, 3])
    assert wrong_order > 0.01


def test_main_reports_each_run_folder_against_the_first(tmp_path):
    """Two run folders: one exact, one whose estimate is the ground truth at 97 %: the first has zero errors,
    the second a rigid ATE above zero, a similarity ATE of zero and scale 1/0.97."""
    from neds_slam.evaluation.trajectory_io import write_tum
    from toolkit.results import read_record

    steps = np.linspace(0.0, 1.0, 20)
    gt = _poses(np.stack([steps, 0.5 * steps ** 2, 0.2 * steps], axis=1))
    for name, scale in (("exact", 1.0), ("short", 0.97)):
        (tmp_path / name).mkdir()
        write_tum(tmp_path / name / "trajectory_gt.txt", steps, gt)
        write_tum(tmp_path / name / "trajectory_est.txt", steps, _poses(scale * gt[:, :3, 3]))
    assert trajectory_errors.main([str(tmp_path / "exact"), str(tmp_path / "short"), "--gaps", "1", "30",
                                   "--record", str(tmp_path)]) == 0
    (path,) = tmp_path.glob("*_cpu_trajectory_errors.json")
    exact, short = read_record(path)["rows"]
    assert exact["ate_rigid_cm"] < 1e-6 and exact["rpe_1_cm"] < 1e-6 and exact["scale"] == pytest.approx(1.0)
    assert short["ate_rigid_cm"] > 0.1 and short["ate_similarity_cm"] < 1e-4
    assert short["scale"] == pytest.approx(1 / 0.97, rel=1e-6)
    assert short["rpe_30_cm"] is None  # a gap longer than the run has no pairs
