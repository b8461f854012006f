"""A launch split over CPU threads: every part runs, from many rendering threads at once, while the
shared pool is replaced by a larger one."""

from __future__ import annotations

import sys
import threading

import pytest

from wsplat import cpu_parts


@pytest.fixture
def fresh_pool(monkeypatch):
    """An empty pool slot for the test, shut down after it (the renderer's own pool is left alone)."""
    monkeypatch.setattr(cpu_parts, "_cpu_pool", None)
    yield
    if cpu_parts._cpu_pool is not None:
        cpu_parts._cpu_pool.shutdown(wait=True)


def test_parts_are_submitted_while_another_thread_replaces_the_pool(fresh_pool):
    """Threads asking for ever more parts (as with more than 2 cores) make the pool be replaced while the
    others are between getting it and submitting to it: every launch still runs all its parts, and no
    'cannot schedule new futures after shutdown' RuntimeError escapes."""
    kernel, device = object(), "cpu"
    cpu_parts._launched_once.add((kernel, device))  # past the first, serial, launch
    threads, rounds = 8, 60
    done = [0] * threads
    errors: list[BaseException] = []
    start = threading.Barrier(threads)

    def worker(index: int) -> None:
        start.wait()
        try:
            for round_ in range(rounds):
                parts = 2 + (round_ * threads + index) % 64  # growing requests replace the pool often
                ran = []
                cpu_parts.run_in_parts(kernel, device, parts, ran.append)
                assert sorted(ran) == list(range(parts))
                done[index] += 1
        except BaseException as error:  # noqa: BLE001 - reported by the main thread
            errors.append(error)

    previous = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads often, so that the window between get and submit is hit
    try:
        pool = [threading.Thread(target=worker, args=(i,)) for i in range(threads)]
        for thread in pool:
            thread.start()
        for thread in pool:
            thread.join()
    finally:
        sys.setswitchinterval(previous)
        cpu_parts._launched_once.discard((kernel, device))
    assert not errors, errors[:1]
    assert done == [rounds] * threads
