"""One writer per output (neds_slam/common/locks.py): a live holder refuses the second, a dead one's lock is
taken over, and every exit gives the lock back."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from neds_slam.common import locks

HOLDER = ("import sys; from neds_slam.common.locks import FolderLock\n"
          "with FolderLock(sys.argv[1], 'run'):\n"
          "    print('held', flush=True)\n"
          "    sys.stdin.read()\n")


class Holder:
    """A second process holding the lock of `target` until `release()` (it waits on its stdin, no sleep)."""

    def __init__(self, target: Path) -> None:
        root = Path(__file__).resolve().parents[3]
        self.process = subprocess.Popen([sys.executable, "-c", HOLDER, str(target)], stdin=subprocess.PIPE,
                                        stdout=subprocess.PIPE, text=True, cwd=root)
        assert self.process.stdout.readline().strip() == "held"

    @property
    def pid(self) -> int:
        return self.process.pid

    def release(self) -> None:
        self.process.stdin.close()
        assert self.process.wait(timeout=60) == 0


@pytest.fixture
def holder():
    """Start a Holder on a path; each is released at the end of the test."""
    started = []

    def start(target: Path) -> Holder:
        started.append(Holder(target))
        return started[-1]

    yield start
    for process in started:
        if process.process.poll() is None:
            process.release()


def test_a_lock_held_by_another_live_process_is_refused_naming_it(tmp_path, holder):
    """The second writer gets a LockedError naming the output and the holder's pid; after the holder ends, it
    gets the lock."""
    out = tmp_path / "run"
    first = holder(out)
    with pytest.raises(locks.LockedError, match=rf"{out}: in use by the run of pid {first.pid} .*kill {first.pid}"):
        locks.FolderLock(out, "run").acquire()
    first.release()
    with locks.FolderLock(out, "run"):
        info = json.loads(locks.lock_file(out).read_text())
        assert info["pid"] != first.pid
    assert not locks.lock_file(out).exists()


def test_a_stale_lock_of_a_dead_process_is_taken_over_with_a_line(tmp_path, capsys):
    """A lock file left by a killed process (no flock on it) is taken over, and the user is told whose it was."""
    out = tmp_path / "run"
    out.mkdir()
    locks.lock_file(out).write_text(json.dumps({"pid": 2 ** 22 + 12345, "host": "elsewhere", "what": "run"}))
    with locks.FolderLock(out, "run"):
        assert json.loads(locks.lock_file(out).read_text())["pid"] != 2 ** 22 + 12345
    err = capsys.readouterr().err
    assert f"{out}: taking over the lock left by the run of pid {2 ** 22 + 12345} on elsewhere" in err
    assert not locks.lock_file(out).exists()


def test_the_lock_is_released_on_an_exception_and_its_made_folders_removed(tmp_path):
    """An error inside the lock gives it back: its file and the parent folders made for it are gone."""
    out = tmp_path / "a" / "b" / "run"
    with pytest.raises(RuntimeError):
        with locks.FolderLock(out, "run"):
            assert locks.lock_file(out).is_file()
            raise RuntimeError("boom")
    assert not (tmp_path / "a").exists()


def test_claim_keeps_the_lock_for_its_scope_only(tmp_path, holder):
    """Inside a scope a claimed output stays locked for others until the scope ends; outside one, claim only
    checks (and refuses a live holder)."""
    out = tmp_path / "render"
    with locks.scope():
        locks.claim(out, "render")
        locks.claim(out, "render")  # re-entrant within one process
        assert json.loads(locks.lock_file(out).read_text())["what"] == "render"
    assert not locks.lock_file(out).exists()
    locks.claim(out, "render")
    assert not locks.lock_file(out).exists()
    other = holder(out)
    with pytest.raises(locks.LockedError, match=str(other.pid)):
        locks.claim(out, "render")


def test_sigterm_gives_the_lock_back_and_sigkill_leaves_a_lock_the_next_writer_takes(tmp_path, capsys):
    """A holder stopped by SIGTERM (which the command line turns into an exception) removes its lock file; one
    killed by SIGKILL leaves it, unlocked, and the next writer takes it over."""
    import signal

    out = tmp_path / "run"
    script = ("import sys; from neds_slam.common.interrupts import TerminateRaises\n"
              "from neds_slam.common.locks import FolderLock\n"
              "with TerminateRaises(), FolderLock(sys.argv[1], 'run'):\n"
              "    print('held', flush=True)\n"
              "    sys.stdin.read()\n")
    root = Path(__file__).resolve().parents[3]
    for sig in (signal.SIGTERM, signal.SIGKILL):
        process = subprocess.Popen([sys.executable, "-c", script, str(out)], stdin=subprocess.PIPE,
                                   stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=root)
        assert process.stdout.readline().strip() == "held"
        process.send_signal(sig)
        process.wait(timeout=60)
        process.stdin.close()
        assert locks.lock_file(out).exists() == (sig == signal.SIGKILL)
    with locks.FolderLock(out, "run"):
        pass
    assert f"taking over the lock left by the run of pid {process.pid}" in capsys.readouterr().err


def test_a_writable_output_in_a_folder_the_user_cannot_write_is_written_unlocked_with_a_line(tmp_path, capsys):
    """Where the lock file cannot be made but the output itself is writable (an existing folder in a
    read-only parent), the writer goes on as before the locks, saying it is not locked; a missing output
    there is an error naming it."""
    import os

    if os.geteuid() == 0:
        pytest.skip("root writes through any permission bits")
    parent = tmp_path / "shared"
    (parent / "mine").mkdir(parents=True)
    parent.chmod(0o500)
    try:
        with locks.FolderLock(parent / "mine", "run"):
            pass
        assert f"warning: {parent / 'mine'}: not locked" in capsys.readouterr().err
        with pytest.raises(PermissionError, match=str(parent / "new")):
            locks.FolderLock(parent / "new", "run").acquire()
    finally:
        parent.chmod(0o700)


def test_a_full_disk_at_the_lock_names_the_output_and_leaves_no_lock_file(tmp_path, monkeypatch):
    """A lock file that cannot be written (ENOSPC) raises an OSError naming the user's output, not the lock
    file or nothing, and leaves no empty lock file behind."""
    import errno
    import os

    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    target = tmp_path / "map.ply"
    monkeypatch.setattr(locks.os, "write", full)
    with pytest.raises(OSError) as caught:
        locks.FolderLock(target, "export").acquire()
    monkeypatch.undo()
    assert caught.value.errno == errno.ENOSPC and caught.value.filename == str(target)
    assert os.listdir(tmp_path) == []
