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
