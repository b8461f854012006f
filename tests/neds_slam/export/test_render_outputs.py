"""`neds-slam render` keeps what the user has: a non-empty --out (a user's frames, or a previous render) is
refused without --overwrite, which leaves no old frame beside the new ones; every numeric option has a range."""

from __future__ import annotations

import json

import pytest

from neds_slam.cli import main
from tests.neds_slam.export.export_fixtures import one_line_error

SMALL = ["--width", "16", "--height", "12", "--device", "cpu"]




def frames(folder) -> list[str]:
    return sorted(p.name for p in (folder / "color").iterdir())


def test_a_users_frame_in_out_is_not_replaced(run_dir, tmp_path, capsys):
    """The issue's case: render overwrote a user's existing color/000000.png."""
    out = tmp_path / "mine"
    (out / "color").mkdir(parents=True)
    (out / "color" / "000000.png").write_bytes(b"the user's own image")
    assert main(["render", str(run_dir), "--out", str(out), *SMALL]) == 2
    one_line_error(capsys, str(out), "not empty", "--overwrite")
    assert (out / "color" / "000000.png").read_bytes() == b"the user's own image"


def test_a_second_render_is_refused_and_overwrite_leaves_no_old_frame(run_dir, tmp_path, capsys):
    """A second render into the folder used to leave the first one's later frames mixed with the new; now
    it is refused, and --overwrite with fewer views leaves exactly the new views."""
    out = tmp_path / "renders"
    assert main(["render", str(run_dir), "--out", str(out), *SMALL]) == 0
    assert frames(out) == ["000000.png", "000001.png", "000002.png"]
    capsys.readouterr()
    assert main(["render", str(run_dir), "--out", str(out), *SMALL]) == 2
    one_line_error(capsys, str(out), "holds a render (3 views", "--overwrite")
    assert main(["render", str(run_dir), "--out", str(out), "--every", "2", "--overwrite", *SMALL]) == 0
    assert frames(out) == ["000000.png", "000001.png"]
    assert sorted(p.name for p in (out / "depth").iterdir()) == ["000000.png", "000001.png"]
    assert json.loads((out / ".neds-render.json").read_text())["complete"] is True


def test_an_existing_video_is_kept_without_overwrite(run_dir, tmp_path, capsys):
    """--video onto an existing file is refused (before any frame is written); never onto the map."""
    video = tmp_path / "holiday.mp4"
    video.write_bytes(b"the user's film")
    assert main(["render", str(run_dir), "--out", str(tmp_path / "r"), "--video", str(video), *SMALL]) == 2
    one_line_error(capsys, "holiday.mp4", "exists")
    assert video.read_bytes() == b"the user's film" and not (tmp_path / "r").exists()
    assert main(["render", str(run_dir), "--out", str(tmp_path / "r"), "--video", str(run_dir / "map.pt"),
                 "--overwrite", *SMALL]) == 2
    one_line_error(capsys, "map.pt", "an input of this command")


@pytest.mark.parametrize("option, value, allowed", [
    ("--orbit-radius", "nan", "(0, inf)"), ("--orbit-elevation", "nan", "[-80, 80]"),
    ("--orbit-elevation", "90", "[-80, 80]"), ("--orbit-elevation", "-89.999", "[-80, 80]"),
    ("--width", "-5", "[1, 16384]"), ("--width", "0", "[1, 16384]"), ("--orbit-frames", "0", "[1, 100000]"),
    ("--orbit-frames", "100000000", "[1, 100000]"),
    ("--fps", "0", "(0, 1000]"), ("--fps", "1e9", "(0, 1000]"), ("--every", "0", "[1, inf)"),
])
def test_numeric_options_out_of_range_are_one_line(run_dir, tmp_path, capsys, option, value, allowed):
    """NaN orbits rendered black images with exit 0, elevation 90 was a traceback, --width -5 too, 10^8 orbit
    views were accepted (days of rendering); each is now one line naming the option and its range, and
    nothing is written."""
    out = tmp_path / "r"
    args = ["render", str(run_dir), "--out", str(out), "--trajectory", "orbit", "--device", "cpu", option, value]
    assert main(args) == 2
    one_line_error(capsys, f"{option}: ", "out of range", allowed)
    assert not out.exists()


@pytest.mark.parametrize("stop", [KeyboardInterrupt, OSError])
def test_an_interrupted_overwrite_keeps_the_old_render(run_dir, tmp_path, capsys, monkeypatch, stop):
    """An interrupted (or failed) `render --overwrite` had already removed the old frames; now the new render
    is written beside the folder and replaces the old only when whole, so the old is left as it was."""
    from neds_slam.commands import render as render_command
    from tests.neds_slam.test_bad_inputs import checksums

    out = tmp_path / "renders"
    assert main(["render", str(run_dir), "--out", str(out), *SMALL]) == 0
    before = checksums(out)
    real, calls = render_command.render_splats_view, []

    def second_view_fails(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise stop("stopped at the second view")
        return real(*args, **kwargs)

    monkeypatch.setattr(render_command, "render_splats_view", second_view_fails)
    assert main(["render", str(run_dir), "--out", str(out), "--every", "2", "--overwrite", *SMALL]) in (2, 130)
    assert len(calls) == 2 and checksums(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["renders", "run"]  # no staging folder left
    monkeypatch.setattr(render_command, "render_splats_view", real)
    assert main(["render", str(run_dir), "--out", str(out), "--every", "2", "--overwrite", *SMALL]) == 0
    assert frames(out) == ["000000.png", "000001.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["renders", "run"]


def test_a_render_into_a_new_folder_that_fails_leaves_nothing(run_dir, tmp_path, capsys, monkeypatch):
    """A render into a new --out whose disk fills midway is one line naming --out's frame (not the hidden
    folder it was written in), and leaves no folder (nor a staging folder) behind."""
    import os

    calls = []
    real = os.fsync

    def disk_fills(fd):
        calls.append(fd)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real(fd)

    monkeypatch.setattr(os, "fsync", disk_fills)
    assert main(["render", str(run_dir), "--out", str(tmp_path / "new"), *SMALL]) == 2
    line = one_line_error(capsys, f"{tmp_path / 'new'}/", ".png: cannot write: No space left on device")
    assert ".partial-" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_killed_renders_staging_folder_is_removed_by_the_next_render(run_dir, tmp_path):
    """A render killed outright (SIGKILL) leaves its hidden staging folder; the next render into the same
    --out removes it (its process is gone), and leaves one of a live process alone."""
    import os

    dead = tmp_path / ".renders.partial-999999999"  # above Linux's largest pid: no such process
    live = tmp_path / f".renders.partial-{os.getppid()}"
    for folder in (dead, live):
        (folder / "color").mkdir(parents=True)
        (folder / "color" / "000000.png").write_bytes(b"half a frame")
    assert main(["render", str(run_dir), "--out", str(tmp_path / "renders"), *SMALL]) == 0
    assert not dead.exists() and live.exists()
    assert frames(tmp_path / "renders") == ["000000.png", "000001.png", "000002.png"]


def test_an_image_of_too_many_pixels_is_one_line_before_any_allocation(run_dir, tmp_path, capsys):
    """--width 16384 --height 16384 passed each side's range and died in the allocator (a traceback asking for
    6 GB); the product is now bounded (8192 x 8192) and refused in one line, nothing written."""
    out = tmp_path / "r"
    args = ["render", str(run_dir), "--out", str(out), "--trajectory", "orbit", "--device", "cpu",
            "--width", "16384", "--height", "16384"]
    assert main(args) == 2
    one_line_error(capsys, "--width x --height: ", "16384 x 16384", "out of range", "8192 x 8192")
    assert not out.exists()
