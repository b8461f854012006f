"""The rule of every command that writes (neds_slam/common/outputs.py): no existing file replaced without
--overwrite, never an input, and folders installed whole."""

from __future__ import annotations

import os

import pytest

from neds_slam.common.errors import OutputError
from neds_slam.common.outputs import FolderClaim, check_distinct, check_output_file, install_folder, staging_folder


def test_an_existing_file_needs_overwrite(tmp_path):
    """A file that exists is refused, naming the flag and --overwrite; with --overwrite it may be written."""
    path = tmp_path / "mine.ply"
    path.write_text("the user's")
    with pytest.raises(OutputError, match=r"--ply .*mine.ply: exists .*--overwrite"):
        check_output_file(path, "--ply")
    assert check_output_file(path, "--ply", overwrite=True) == path


def test_an_input_is_refused_even_with_overwrite(tmp_path):
    """The file read (here through a symbolic link and a hard link too) is never an output."""
    source = tmp_path / "map.pt"
    source.write_bytes(b"map")
    (tmp_path / "link.pt").symlink_to(source)
    os.link(source, tmp_path / "hard.pt")
    for alias in (source, tmp_path / "link.pt", tmp_path / "hard.pt", tmp_path / "sub" / ".." / "map.pt"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        with pytest.raises(OutputError, match="an input of this command"):
            check_output_file(alias, "--ply", inputs=[source], overwrite=True)


def test_a_folder_or_a_missing_folder_is_refused(tmp_path):
    """An output that is a folder, or inside a folder that does not exist, is named."""
    with pytest.raises(OutputError, match="is a folder"):
        check_output_file(tmp_path, "--usd")
    with pytest.raises(OutputError, match="does not exist"):
        check_output_file(tmp_path / "no" / "x.ply", "--ply")
    assert check_output_file(tmp_path / "made" / "v.mp4", "--video", created=tmp_path / "made")


def test_two_options_on_one_file_are_refused(tmp_path):
    """--usd and --ply naming one file would have the second replace the first."""
    with pytest.raises(OutputError, match="--usd and --ply: both name"):
        check_distinct({"--usd": tmp_path / "a", "--ply": tmp_path / "." / "a"})
    check_distinct({"--usd": tmp_path / "a", "--ply": None})


def test_a_folder_claim_tells_own_empty_and_other(tmp_path):
    """A folder with the marker is the command's own (with what it was made from), others are refused."""
    empty = FolderClaim.of(tmp_path / "new", ".marker.json")
    assert empty.empty and not empty.own
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match=r"not empty and not a thing \(1 entries: notes.txt\)"):
        FolderClaim.of(tmp_path / "other", ".marker.json").refuse_other("a thing", overwrite=False)
    FolderClaim.of(tmp_path / "other", ".marker.json").refuse_other("a thing", overwrite=True)
    (tmp_path / "own").mkdir()
    FolderClaim.of(tmp_path / "own", ".marker.json").write_marker({"frames": 3})
    own = FolderClaim.of(tmp_path / "own", ".marker.json")
    assert own.own and own.differences({"frames": 3}) == [] and own.differences({"frames": 4}) == ["frames: 3 -> 4"]


def test_a_staged_folder_replaces_an_empty_one_and_the_old_files_it_is_told(tmp_path):
    """Into a missing folder the staged one is renamed; into a used one, the previous work's files are
    removed first, so none stays beside the new ones, and other files are kept."""
    target = tmp_path / "out"
    staged = staging_folder(target)
    (staged / "a.txt").write_text("new")
    install_folder(staged, target)
    assert sorted(p.name for p in target.iterdir()) == ["a.txt"] and not staged.exists()
    (target / "old_frame.png").write_text("old")
    (target / "keep.txt").write_text("user's")
    staged = staging_folder(target)
    (staged / "sub").mkdir()
    (staged / "sub" / "b.txt").write_text("new")
    install_folder(staged, target, remove=[target / "old_frame.png", target / "a.txt"])
    assert sorted(str(p.relative_to(target)) for p in target.rglob("*") if p.is_file()) == ["keep.txt", "sub/b.txt"]


def test_a_killed_writers_staging_folder_is_cleared(tmp_path):
    """A staging folder left by a process that no longer exists is removed by the next one."""
    leftover = tmp_path / ".out.partial-999999999"
    leftover.mkdir()
    staged = staging_folder(tmp_path / "out")
    assert not leftover.exists() and staged.name == f".out.partial-{os.getpid()}"
