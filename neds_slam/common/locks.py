"""One writer per output: a lock per run folder, sweep folder and export or render output.

Two `run`s into one `--out` both exited 0 and left a folder mixing their files; so did `--resume` or
`--overwrite` into a live run, and two sweeps into one folder. Each writer now takes the lock of what it
writes before it looks at it, and the second is refused in one line naming the output and the process
that holds it.

The lock is a file beside the output, `.<name>.neds-lock` (beside, not inside: a folder's emptiness and
its rename into place stay as they were), holding the holder's pid, host and start time, and locked with
`fcntl.flock` while the holder runs. The kernel drops a flock when its process ends, however it ends, so a
lock file left by a killed process (SIGKILL, a power cut) is recognised as stale, said so in a line and
taken over. A holder removes its file on any exit it sees (return, exception, Ctrl-C, SIGTERM through
`neds_slam.common.interrupts.TerminateRaises`).

`FolderLock` is the context manager for one output. `claim(path, what)` is for code that checks an output
before writing it (`neds_slam.common.outputs`): inside a `scope()` (the `neds-slam` command line opens one
per command) the lock is kept until the scope ends; outside one, the output is only checked to be free.
Within one process a lock is re-entrant (a sweep's dataset checked twice, a run inside `run_sequence`).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Iterator

from neds_slam.common.errors import UserError
from neds_slam.common.text_files import parse_json

SUFFIX = ".neds-lock"


class LockedError(UserError):
    """Another live process writes the output (the message names it and the process)."""


def lock_file(target: str | os.PathLike) -> Path:
    """The lock file of `target` (a folder or file): `.<name>.neds-lock` beside it, through links resolved."""
    target = Path(os.path.abspath(target))
    parent = target.parent.resolve() if target.parent.exists() else target.parent
    resolved = target.resolve() if target.exists() else parent / target.name
    return resolved.parent / f".{resolved.name}{SUFFIX}"


_registry_guard = threading.Lock()
_held: dict[Path, list] = {}  # lock file -> [fd, count, folders made]: what this process holds (re-entrant)


def _holder_text(info: dict) -> str:
    pid, host = info.get("pid", "?"), info.get("host", "?")
    started = info.get("started")
    since = ""
    if isinstance(started, (int, float)):
        since = f", since {time.strftime('%Y-%m-%d %H:%M:%S UTC', time.gmtime(started))}"
    what = info.get("what") or "process"
    return f"{what} of pid {pid} on {host}{since}"


def _read_info(fd: int) -> dict:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        info = parse_json(os.read(fd, 4096).decode("utf-8") or "{}")
    except (OSError, ValueError):
        return {}
    return info if isinstance(info, dict) else {}


def process_exists(pid: object) -> bool:
    """Whether a process `pid` runs on this machine (another user's counts); False for what is no pid."""
    if isinstance(pid, bool) or not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class FolderLock:
    """The lock of one output (a folder or a file), held between `acquire` and `release` (or as a context
    manager).

    Args:
        target: the output folder or file; it need not exist (a missing parent folder is made for the lock
            file and removed again on release when still empty).
        what: what writes it, for the messages ("run", "sweep", "render", ...).
    """

    def __init__(self, target: str | os.PathLike, what: str = "writer") -> None:
        self.target = Path(target)
        self.what = what
        self.path = lock_file(self.target)
        self._holding = False

    def __enter__(self) -> "FolderLock":
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def acquire(self) -> None:
        """Take the lock.

        Raises:
            LockedError: another live process holds it (naming `target`, its pid and host).
            OSError: the lock file cannot be made (named after `target`, the user's path).
        """
        with _registry_guard:
            entry = _held.get(self.path)
            if entry is not None:
                entry[1] += 1
                self._holding = True
                return
            fd, made = self._open_locked()
            _held[self.path] = [fd, 1, made]
            self._holding = True

    def _open_locked(self) -> tuple[int | None, list[Path]]:
        made = _make_parents(self.path.parent, self.target)
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            except OSError as error:
                _remove_made(made)
                if error.errno in (errno.EACCES, errno.EPERM, errno.EROFS) and os.access(self.target, os.W_OK):
                    # A writable output in a folder this user may not write to: it worked before the locks,
                    # so it still does, unlocked, with a line saying so.
                    print(f"warning: {self.target}: not locked ({self.path.parent} is not writable); another "
                          "writer at the same time would not be noticed", file=sys.stderr)
                    return None, []
                raise OSError(error.errno, error.strerror or str(error), str(self.target)) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as error:
                info = _read_info(fd)
                os.close(fd)
                if error.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise OSError(error.errno, error.strerror or str(error), str(self.target)) from None
                _remove_made(made)
                holder = _holder_text(info) if info else "another process"
                pid = info.get("pid")
                raise LockedError(f"{self.target}: in use by the {holder}; wait for it to end"
                                  + (f" or stop it (kill {pid})" if isinstance(pid, int) else "")
                                  + f", or choose another output") from None
            # The file may have been removed by its previous holder between our open and our flock: then
            # the lock is on a file nobody else will see; open the one at the path again.
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            break
        previous = _read_info(fd)
        if previous:
            alive = previous.get("host") == socket.gethostname() and process_exists(previous.get("pid"))
            state = "not holding it" if alive else "no longer running"
            print(f"{self.target}: taking over the lock left by the {_holder_text(previous)} ({state})",
                  file=sys.stderr)
        info = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time(), "what": self.what,
                "target": str(self.target)}
        try:
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, json.dumps(info).encode("utf-8"))
        except OSError as error:  # a full disk: no lock file left behind, the user's path named
            with contextlib.suppress(OSError):
                os.unlink(self.path)
            os.close(fd)
            _remove_made(made)
            raise OSError(error.errno, error.strerror or str(error), str(self.target)) from None
        return fd, made

    def release(self) -> None:
        """Give the lock back (its file removed); nothing when not held."""
        if not self._holding:
            return
        self._holding = False
        with _registry_guard:
            entry = _held.get(self.path)
            if entry is None:
                return
            entry[1] -= 1
            if entry[1] > 0:
                return
            del _held[self.path]
            fd, made = entry[0], entry[2]
            if fd is None:  # not locked (`_open_locked`)
                return
            try:
                if os.fstat(fd).st_ino == os.stat(self.path).st_ino:
                    os.unlink(self.path)
            except OSError:
                pass
            os.close(fd)
        _remove_made(made)


def _remove_made(made: list[Path]) -> None:
    """Remove the folders `_make_parents` made (innermost first), as far as they are empty."""
    for folder in reversed(made):
        try:
            folder.rmdir()
        except OSError:
            break


def _make_parents(folder: Path, target: Path) -> list[Path]:
    """Make `folder` and its missing parents; returns those made, outermost first."""
    missing = []
    current = folder
    while not current.exists():
        missing.append(current)
        if current.parent == current:
            break
        current = current.parent
    made = []
    for path in reversed(missing):
        try:
            path.mkdir()
        except FileExistsError:
            continue
        except OSError as error:
            for done in reversed(made):
                with contextlib.suppress(OSError):
                    done.rmdir()
            raise OSError(error.errno, error.strerror or str(error), str(target)) from None
        made.append(path)
    return made


_scopes: list[list[FolderLock]] = []


@contextlib.contextmanager
def scope() -> Iterator[None]:
    """Within it, `claim` keeps each lock it takes; all are released when it ends, however it ends."""
    held: list[FolderLock] = []
    _scopes.append(held)
    try:
        yield
    finally:
        _scopes.remove(held)
        for lock in reversed(held):
            lock.release()


def claim(target: str | os.PathLike, what: str) -> None:
    """Lock `target` for this writer until the current `scope` ends; outside a scope, only check that no
    other live process holds it.

    Raises:
        LockedError: another live process holds it.
    """
    lock = FolderLock(target, what)
    lock.acquire()
    if _scopes:
        _scopes[-1].append(lock)
    else:
        lock.release()
