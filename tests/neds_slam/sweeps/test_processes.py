"""A sweep's (or ablation's) worker processes end when the process that started them is SIGKILLed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

SCRIPT = """
import os, sys, time
from neds_slam.sweeps.processes import worker_pool
{make_pool}
worker = pool.submit(os.getpid).result()
pool.submit(time.sleep, 120)  # a run in progress
print(worker, flush=True)
sys.stdin.read()
"""
OURS = "pool = worker_pool(1)"
PLAIN = ("import multiprocessing\nfrom concurrent.futures import ProcessPoolExecutor\n"
         "pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context('spawn'))")


def _children(pid: int) -> set[int]:
    found = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        found.update(int(p) for p in (task / "children").read_text().split())
    return found


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _left_after_sigkill(make_pool: str, wait_s: float) -> set[int]:
    """The processes the script's pool started that are still running `wait_s` after SIGKILL of the script."""
    script = subprocess.Popen([sys.executable, "-c", SCRIPT.format(make_pool=make_pool)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True, cwd=Path(__file__).resolve().parents[3])
    try:
        worker = int(script.stdout.readline())
        started = _children(script.pid)
        assert worker in started  # the worker, and the resource tracker beside it
        os.kill(script.pid, signal.SIGKILL)
        script.wait()
        deadline = time.monotonic() + wait_s
        while time.monotonic() < deadline and any(_alive(pid) for pid in started):
            time.sleep(0.1)
        return {pid for pid in started if _alive(pid)}
    finally:
        for pid in _children(script.pid) if _alive(script.pid) else ():
            os.kill(pid, signal.SIGKILL)
        script.kill()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_and_resource_tracker_end_with_a_sigkilled_parent():
    """The issue's case: a SIGKILLed sweep left its worker (mid-run) and resource tracker alive; now both
    are gone within seconds of the kill."""
    left = _left_after_sigkill(OURS, wait_s=10.0)
    assert left == set()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_plain_pool_would_leave_its_worker():
    """The same script with a plain spawned pool leaves its worker running: the check above can fail."""
    left = _left_after_sigkill(PLAIN, wait_s=1.0)
    try:
        assert left
    finally:
        for pid in left:
            os.kill(pid, signal.SIGKILL)
