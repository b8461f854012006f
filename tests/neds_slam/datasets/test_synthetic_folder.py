"""`neds-slam synth DIR` writes the room whole or not at all: the same scene again is left alone, another
one (or a folder that is no scene) is refused without --overwrite, and --overwrite leaves a consistent
dataset; numeric options have ranges."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from neds_slam.cli import main
from neds_slam.datasets.synthetic_folder import MARKER

TINY = ["--width", "16", "--height", "12"]


def checksums(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_the_same_scene_again_changes_nothing(tmp_path, capsys):
    """A second synth with the same options says so and leaves every file as it was."""
    out = tmp_path / "room"
    assert main(["synth", str(out), "--frames", "3", *TINY]) == 0
    before = checksums(out)
    assert main(["synth", str(out), "--frames", "3", *TINY]) == 0
    assert "already holds this scene" in capsys.readouterr().out
    assert checksums(out) == before and MARKER in before


def test_another_scene_is_refused_and_overwrite_replaces_it_whole(tmp_path, capsys):
    """The issue's case: synth over a dataset rewrote some frames and left others. Refused now, naming
    what differs; with --overwrite the dataset has exactly the new frames."""
    out = tmp_path / "room"
    assert main(["synth", str(out), "--frames", "4", *TINY]) == 0
    before = checksums(out)
    capsys.readouterr()
    assert main(["synth", str(out), "--frames", "2", "--seed", "1", *TINY]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "frames: 4 -> 2" in err and "seed: 0 -> 1" in err and "--overwrite" in err
    assert checksums(out) == before
    assert main(["synth", str(out), "--frames", "2", "--seed", "1", "--overwrite", *TINY]) == 0
    names = sorted(p.name for p in (out / "results").iterdir())
    assert names == ["depth000000.png", "depth000001.png", "frame000000.jpg", "frame000001.jpg"]
    assert len((out / "traj.txt").read_text().splitlines()) == 2
    assert [p for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging folder left


def test_a_folder_that_is_no_scene_is_refused(tmp_path, capsys):
    """A non-empty folder of the user's is refused, and left as it was."""
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "chapter1.tex").write_text("mine")
    assert main(["synth", str(out), "--frames", "2", *TINY]) == 2
    assert "not empty and not a synthetic scene" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["chapter1.tex"]


@pytest.mark.parametrize("option, value", [("--depth-noise", "nan"), ("--depth-noise", "-0.1"), ("--frames", "0"),
                                           ("--hole-fraction", "1"), ("--width", "4"), ("--seed", "-1")])
def test_numeric_options_out_of_range_write_nothing(tmp_path, capsys, option, value):
    """`--depth-noise nan` added no noise; each bad value is now one line naming the option."""
    out = tmp_path / "room"
    assert main(["synth", str(out), *TINY, option, value]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"neds-slam: error: {option}: ") and "out of range" in err
    assert not out.exists()


def test_an_interrupted_synth_leaves_no_dataset(tmp_path, monkeypatch):
    """A failure half-way (here the fourth frame) leaves neither the folder nor its staging folder."""
    from neds_slam.datasets import synthetic

    real = synthetic.write_labels
    calls = []

    def failing(path, labels):
        calls.append(path)
        if len(calls) > 6:
            raise KeyboardInterrupt
        real(path, labels)

    monkeypatch.setattr(synthetic, "write_labels", failing)
    with pytest.raises(KeyboardInterrupt):
        main(["synth", str(tmp_path / "room"), "--frames", "5", *TINY, "--debug"])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("frames", ["100000000", "100001"])
def test_an_absurd_frame_count_is_refused_before_anything_is_made(tmp_path, capsys, frames):
    """`synth --frames 100000000` allocated its whole trajectory (13 GB) first; now it is one line with the
    bound (100000 frames, about an hour at 30 fps), and nothing is written."""
    out = tmp_path / "room"
    assert main(["synth", str(out), *TINY, "--frames", frames]) == 2
    err = capsys.readouterr().err
    assert err == f"neds-slam: error: --frames: {frames} is out of range; allowed: [1, 100000]\n"
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_an_image_of_too_many_pixels_is_refused_before_anything_is_made(tmp_path, capsys):
    """`synth --width 16384 --height 16384` passed each side's range and ran out of memory on its first frame
    (a traceback, or the kernel's kill in a sweep); the product is bounded (8192 x 8192), one line."""
    out = tmp_path / "room"
    assert main(["synth", str(out), "--frames", "1", "--width", "16384", "--height", "16384"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("neds-slam: error: --width x --height: 16384 x 16384 = 268435456 pixels is out of range")
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_scene_is_made_part_by_part(tmp_path, monkeypatch):
    """The trajectory is made TRAJECTORY_CHUNK poses at a time while frames are written (memory does not
    grow with --frames), and traj.txt is the same as the whole trajectory's, frame for frame."""
    import numpy as np

    from neds_slam.datasets import synthetic

    asked = []
    real = synthetic.camera_trajectory

    def recording(frames, *, seed=0, start=0, stop=None):
        asked.append((start, stop))
        return real(frames, seed=seed, start=start, stop=stop)

    monkeypatch.setattr(synthetic, "TRAJECTORY_CHUNK", 2)
    monkeypatch.setattr(synthetic, "camera_trajectory", recording)
    synthetic.write_synthetic_scene(tmp_path / "room", frames=5, width=16, height=12, seed=2)
    assert asked == [(0, 2), (2, 4), (4, 6)]
    written = np.loadtxt(tmp_path / "room" / "traj.txt").reshape(5, 4, 4)
    np.testing.assert_allclose(written, real(5, seed=2), atol=1e-12)
    assert len(list((tmp_path / "room" / "results").glob("frame*.jpg"))) == 5


def test_a_part_of_the_trajectory_is_that_part_of_the_whole():
    """camera_trajectory(start=, stop=) gives the very bits of those poses in the whole trajectory."""
    import numpy as np

    from neds_slam.datasets.synthetic import camera_trajectory

    whole = camera_trajectory(50, seed=3)
    parts = np.concatenate([camera_trajectory(50, seed=3, start=a, stop=a + 7) for a in range(0, 50, 7)])
    assert np.array_equal(parts, whole) and camera_trajectory(50, seed=3, start=48, stop=60).shape == (2, 4, 4)


def test_a_full_disk_names_the_users_folder_not_the_staging_one(tmp_path, capsys, monkeypatch):
    """A write failing in the hidden staging folder (a full disk at frame 1) named `.room.partial-PID/...`;
    now the one line names the file under the user's OUT_DIR, and nothing is left."""
    import errno

    from neds_slam.datasets import synthetic

    def full(path, labels):
        if "000001" in str(path):
            raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr(synthetic, "write_labels", full)
    out = tmp_path / "room"
    assert main(["synth", str(out), "--frames", "2", *TINY]) == 2
    err = capsys.readouterr().err
    assert err == f"neds-slam: error: {out / 'semantic' / 'semantic000001.png'}: No space left on device\n"
    assert list(tmp_path.iterdir()) == []
