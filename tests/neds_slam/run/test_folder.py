"""Atomic run-folder writes and checkpoint loading."""

import json

import numpy as np
import pytest

from neds_slam.run import checkpoint
from neds_slam.run import folder as run_folder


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


def test_a_full_disk_names_the_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    """ENOSPC at a checkpoint was a traceback: torch.save raised a RuntimeError naming neither file nor
    reason. Serialised first, the write's OSError carries the errno and the destination."""
    import errno
    import os

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    path = tmp_path / "checkpoint.pt"
    with pytest.raises(OSError) as error:
        run_folder.torch_save(path, {"x": np.zeros(1000)})
    assert error.value.errno == errno.ENOSPC and error.value.filename == str(path)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("content", [b"", b"garbage", b"PK\x03\x04 cut short"])
def test_a_corrupt_checkpoint_is_a_user_error_without_torchs_advice(tmp_path, content):
    """A checkpoint cut short or not one is a CheckpointError naming the file and what to do."""
    path = tmp_path / "checkpoint.pt"
    path.write_bytes(content)
    with pytest.raises(checkpoint.CheckpointError, match="checkpoint.pt: not a readable checkpoint") as error:
        checkpoint.load_checkpoint(path)
    assert "weights_only" not in str(error.value) and "--overwrite" in str(error.value)


def test_an_unreadable_metrics_file_is_a_run_folder_error(tmp_path):
    """A completed run's metrics.json cut short is refused on resume with the way out, not a traceback."""
    folder = run_folder.RunFolder(tmp_path)
    folder.metrics.write_text('{"psnr": 3')
    with pytest.raises(run_folder.RunFolderError, match="metrics.json: not a readable metrics file"):
        folder.read_metrics()
