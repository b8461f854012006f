"""The one rule of every command that writes (export, render, synth, ablate, sweep; `run` has its run folder's
own, neds_slam/run/folder.py): it never replaces a file it did not create in this run, nor a file it reads,
unless `--overwrite` says so, and it writes each output whole (a temporary file or folder, then a rename) or
not at all.

An output file that exists is refused without `--overwrite`; an input is refused even with it (writing
the PLY over the run's map.pt left a run every later command failed on); so is a file of a run folder
other than the command's own output. An output folder is the command's own (a marker file it wrote, with
what it was made from), empty, or refused; see `FolderClaim`.

Each output checked here is also claimed for this writer (neds_slam/common/locks.py): a second process
writing the same file or folder at the same time is refused in one line naming the one that holds it.
"""

from __future__ import annotations

import glob
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from neds_slam.common import files, locks
from neds_slam.common.errors import OutputError
from neds_slam.common.files import describe_entries, folder_entries
from neds_slam.common.text_files import parse_json


def same_file(a: Path, b: Path) -> bool:
    """Whether `a` and `b` name one file (through links, `..` and hard links too); False if either is missing."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return Path(a).resolve() == Path(b).resolve()


def check_output_file(path: Path, flag: str, *, inputs: Iterable[Path] = (), overwrite: bool = False,
                      created: Path | None = None) -> Path:
    """Check that `path` may be written as the output of `flag`.

    Args:
        path: the file to write.
        flag: the option that named it (for the message).
        inputs: the files the command reads; writing over one is refused whatever the flags.
        overwrite: whether the user allowed replacing an existing file.
        created: a folder the command creates before writing `path` (render's --out for a video in it).

    Raises:
        OutputError: `path` is an input, a folder, in a missing folder, or exists without `overwrite`.
        LockedError: another live process writes `path` now (`locks.claim`).
    """
    path = Path(path)
    for source in inputs:
        if same_file(path, source):
            raise OutputError(f"{flag} {path}: is {source}, an input of this command (a run folder's own files "
                              "and the map read are never written over); choose another file")
    if path.is_dir():
        raise OutputError(f"{flag} {path}: is a folder; give a file name")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir() and not (created is not None and folder.resolve().is_relative_to(Path(created).resolve())):
        what = "is a file, not a folder" if folder.exists() else "does not exist"
        raise OutputError(f"{flag} {path}: cannot write, folder {folder} {what}")
    if path.exists() or path.is_symlink():
        if not overwrite:
            raise OutputError(f"{flag} {path}: exists (this command did not write it now); pass --overwrite to "
                              "replace it, or choose another file")
        if not os.access(path, os.W_OK):
            # A read-only file is replaced only when asked, as rm -f and cp -f do.
            print(f"{path}: read-only; replacing it (--overwrite)")
    locks.claim(path, f"writer of {flag}")
    return path


def check_distinct(outputs: dict[str, Path | None]) -> None:
    """Refuse two options naming one output file (the second would replace the first)."""
    named = [(flag, Path(path)) for flag, path in outputs.items() if path is not None]
    for i, (flag_a, a) in enumerate(named):
        for flag_b, b in named[i + 1:]:
            if a.resolve() == b.resolve():
                raise OutputError(f"{flag_a} and {flag_b}: both name {a}; give each its own file")


@dataclass(frozen=True)
class FolderClaim:
    """What an output folder holds, for a command that marks its folders with `marker` (a JSON file of what
    the work was made from).

    Attributes:
        root: the folder.
        marker: the marker file's name in it.
        saved: the marker's content when the folder is the command's own, else None.
        entries: the folder's entries ([] for a missing or empty folder).
    """

    root: Path
    marker: str
    saved: dict | None
    entries: list[str]

    @classmethod
    def of(cls, root: Path, marker: str) -> "FolderClaim":
        """Look at `root` (nothing is changed) and claim it for this writer (`locks.claim`: a command's
        lock, named after the marker, lasts until the command ends).

        Raises:
            OutputError: `root` is not a folder.
            LockedError: another live process writes into `root` now.
        """
        root = Path(root)
        if root.exists() and not root.is_dir():
            raise OutputError(f"{root}: exists and is not a folder; choose another")
        locks.claim(root, marker.strip(".").removeprefix("neds-").removesuffix(".json"))
        saved = None
        if (root / marker).is_file():
            try:
                saved = parse_json((root / marker).read_text(encoding="utf-8"))
            except (ValueError, UnicodeDecodeError):
                saved = {}  # ours, but unreadable: treated as made from something else
        return cls(root, marker, saved if saved is None or isinstance(saved, dict) else {}, folder_entries(root))

    @property
    def empty(self) -> bool:
        return not self.entries

    @property
    def own(self) -> bool:
        return self.saved is not None

    def refuse_other(self, what: str, overwrite: bool) -> None:
        """Refuse a non-empty folder that is not the command's own, unless `overwrite`."""
        if not self.empty and not self.own and not overwrite:
            raise OutputError(f"{self.root}: not empty and not {what} ({describe_entries(self.entries)}); choose "
                              "another folder, or pass --overwrite to write into it")

    def differences(self, made_from: dict) -> list[str]:
        """'key: saved -> new' for each key whose value differs from the marker's."""
        saved = self.saved or {}
        return [f"{key}: {saved.get(key)!r} -> {made_from.get(key)!r}" for key in sorted(set(saved) | set(made_from))
                if saved.get(key) != made_from.get(key)]

    def write_marker(self, made_from: dict, folder: Path | None = None) -> None:
        """Write the marker (into `folder`, default the root) atomically."""
        files.write_json(Path(folder or self.root) / self.marker, made_from)


def staging_folder(target: Path) -> Path:
    """An empty hidden folder beside `target` to build it in; those a killed process left are removed."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    prefix = f".{target.name}.partial-"
    for leftover in target.parent.glob(f"{glob.escape(prefix)}*"):
        pid = leftover.name[len(prefix):]
        if pid.isdigit() and not locks.process_exists(int(pid)):
            shutil.rmtree(leftover, ignore_errors=True)
    staged = target.parent / f"{prefix}{os.getpid()}"
    shutil.rmtree(staged, ignore_errors=True)
    staged.mkdir()
    return staged


def install_folder(staged: Path, target: Path, *, remove: Iterable[Path] = ()) -> None:
    """Move the finished `staged` folder to `target`.

    A missing or empty `target` is replaced by one rename (whole or nothing). Otherwise `remove` (files of
    the previous work in it) is deleted first, then each staged file moved in over its namesake, so that no
    file of the previous work stays mixed with the new one.
    """
    staged, target = Path(staged), Path(target)
    if not folder_entries(target):
        if target.is_dir():
            target.rmdir()
        os.replace(staged, target)
        return
    for path in remove:
        if path.is_file() or path.is_symlink():
            path.unlink()
    for source in sorted(p for p in staged.rglob("*") if p.is_file()):
        destination = target / source.relative_to(staged)
        destination.parent.mkdir(parents=True, exist_ok=True)
        os.replace(source, destination)
    shutil.rmtree(staged)
