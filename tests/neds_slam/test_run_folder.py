"""Atomic run-folder writes and checkpoint loading."""

import json

import numpy as np
import pytest

from neds_slam import checkpoint, run_folder


def test_failed_write_keeps_the_old_file(tmp_path):
    """A writer that fails half-way leaves the previous content in place and no temporary file behind."""
    path = tmp_path / "metrics.json"
    run_folder.write_json(path, {"psnr": 30.0})

    def half_then_fail(f):
        f.write(b'{"psnr": 3')
        raise RuntimeError("killed")

    with pytest.raises(RuntimeError):
        run_folder.atomic_write(path, half_then_fail)
    assert json.loads(path.read_text()) == {"psnr": 30.0}
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]


def test_json_has_no_nan(tmp_path):
    """Non-finite numbers become null, so every JSON reader accepts metrics.json."""
    path = run_folder.write_json(tmp_path / "m.json", {"a": float("nan"), "b": np.float32(2.5), "c": [np.inf]})
    assert json.loads(path.read_text()) == {"a": None, "b": 2.5, "c": [None]}


def test_intrinsics_json(tmp_path):
    """intrinsics.json holds width, height, fx, fy, cx, cy of K."""
    K = np.array([[600.0, 0, 599.5], [0, 610.0, 339.5], [0, 0, 1]])
    path = run_folder.write_intrinsics(tmp_path / "intrinsics.json", K, 1200, 680)
    assert json.loads(path.read_text()) == {"width": 1200, "height": 680, "fx": 600.0, "fy": 610.0, "cx": 599.5, "cy": 339.5}


def test_checkpoint_round_trip_and_config_guard(tmp_path):
    """A checkpoint loads back; a missing one is None; a different config is refused."""
    path = tmp_path / "checkpoint.pt"
    assert checkpoint.load_checkpoint(path) is None
    checkpoint.save_checkpoint(path, {"next_position": 7, "config_yaml": "a: 1\n"})
    assert checkpoint.load_checkpoint(path, expected_config_yaml="a: 1\n")["next_position"] == 7
    with pytest.raises(checkpoint.CheckpointError):
        checkpoint.load_checkpoint(path, expected_config_yaml="a: 2\n")


def test_checkpoint_of_another_sequence_is_refused(tmp_path):
    """A checkpoint written for one dataset folder is not resumed on another."""
    path = tmp_path / "checkpoint.pt"
    room0 = {"root": "/data/room0", "frames": 2000, "size": [1200, 680]}
    checkpoint.save_checkpoint(path, {"next_position": 3, "dataset": room0})
    assert checkpoint.load_checkpoint(path, expected_dataset=room0)["next_position"] == 3
    with pytest.raises(checkpoint.CheckpointError, match="another sequence"):
        checkpoint.load_checkpoint(path, expected_dataset={**room0, "root": "/data/room1"})
