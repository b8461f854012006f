"""benchmarks/checkpoint_ate.py on a hand-made checkpoint of the synthetic room."""

import numpy as np
import pytest
import torch
import checkpoint_ate  # benchmarks/checkpoint_ate.py (conftest puts benchmarks/ on sys.path)
from neds_slam import datasets
from tests.benchmarks.rooms import tiny_room
from toolkit.results import read_record


def _checkpoint(run_dir, world_from_camera: np.ndarray) -> None:
    """A run folder holding what checkpoint_ate reads: the resolved config and a checkpoint with these poses."""
    run_dir.mkdir()
    (run_dir / "config.yaml").write_text("base: synthetic\n")
    camera_from_world = torch.from_numpy(np.linalg.inv(world_from_camera)).float()
    torch.save({"slam": {"poses": camera_from_world, "positions": list(range(len(world_from_camera)))},
                "next_position": len(world_from_camera), "dataset": {"root": str(tiny_room())}},
               run_dir / "checkpoint.pt")


def test_the_ground_truth_itself_has_no_error_over_any_first_frames(tmp_path):
    """Poses equal to the ground truth: ATE 0 over the first 3 and over all 5 frames done; a row per count."""
    gt = datasets.open(tiny_room()).gt_world_from_camera()[:5]
    _checkpoint(tmp_path / "run", gt)
    assert checkpoint_ate.main([str(tmp_path / "run"), "--first", "3", "9", "--record", str(tmp_path)]) == 0
    (path,) = tmp_path.glob("*_cpu_checkpoint_ate.json")
    rows = read_record(path)["rows"]
    assert [row["first_frames"] for row in rows] == [3, 5]  # 9 is more than were tracked
    assert all(row["ate_rmse_cm"] == pytest.approx(0.0, abs=1e-3) for row in rows)


def test_a_frame_off_by_ten_centimetres_shows_in_the_ate(tmp_path):
    """One of five centres moved 10 cm: an alignment cannot absorb it, so the RMSE is several centimetres."""
    est = datasets.open(tiny_room()).gt_world_from_camera()[:5].copy()
    est[2, 0, 3] += 0.10
    _checkpoint(tmp_path / "run", est)
    assert checkpoint_ate.main([str(tmp_path / "run"), "--record", str(tmp_path)]) == 0
    (path,) = tmp_path.glob("*_cpu_checkpoint_ate.json")
    (row,) = read_record(path)["rows"]
    assert 2.0 < row["ate_rmse_cm"] < 10.0
