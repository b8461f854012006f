"""Worker processes that die with the process that started them.

A sweep or ablation killed with SIGKILL (the OOM killer, `kill -9`, a cluster's scheduler) ran no clean-up:
its spawned workers went on running their runs, writing into run folders nobody watched, and kept the
multiprocessing resource tracker alive with them. Each worker now asks Linux to send it SIGTERM when its
parent dies (prctl PR_SET_PDEATHSIG); elsewhere a daemon thread polls for the parent. The resource tracker
exits by itself once no process holds its pipe. A run a worker was in continues from its last checkpoint
when the sweep is started again.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
from concurrent.futures import ProcessPoolExecutor

PR_SET_PDEATHSIG = 1
POLL_S = 1.0
"""How often a worker without prctl looks whether its parent is still there."""


def die_with_parent(parent_pid: int) -> None:
    """A worker's initializer: SIGTERM this process when `parent_pid` (the process that made the pool)
    is gone."""
    if sys.platform.startswith("linux") and _set_parent_death_signal(signal.SIGTERM):
        if os.getppid() != parent_pid:  # the parent died before the signal was asked for
            os.kill(os.getpid(), signal.SIGTERM)
        return
    threading.Thread(target=_watch_parent, args=(parent_pid,), name="watch-parent", daemon=True).start()


def _set_parent_death_signal(signum: int) -> bool:
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _watch_parent(parent_pid: int) -> None:
    stop = threading.Event()
    while not stop.wait(POLL_S):
        if os.getppid() != parent_pid:
            os.kill(os.getpid(), signal.SIGTERM)
            return


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """`workers` spawned processes (each its own torch and Warp) that end when this process ends, however
    it ends."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=die_with_parent, initargs=(os.getpid(),))
