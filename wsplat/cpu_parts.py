"""Running one launch as several parts on CPU threads (Warp's CPU kernels run on one thread each)."""

from __future__ import annotations

import threading
from concurrent.futures import Future, ThreadPoolExecutor

_launched_once: set = set()
_cpu_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()
"""Guards the pool's replacement and every submission to it: a thread that got the pool must not find
it shut down (replaced by another thread's larger one) when it submits."""


def _submit_parts(parts: int, launch) -> list[Future]:
    """launch(part) for parts 1 to parts - 1 submitted to the shared pool, first grown to parts - 1
    threads if smaller. Getting the pool and submitting happen under one lock: a replaced pool is shut
    down (wait=False: it still runs what it was given) only when no thread is between the two."""
    global _cpu_pool
    with _pool_lock:
        if _cpu_pool is None or _cpu_pool._max_workers < parts - 1:
            if _cpu_pool is not None:
                _cpu_pool.shutdown(wait=False)
            _cpu_pool = ThreadPoolExecutor(max_workers=parts - 1, thread_name_prefix="wsplat-cpu")
        return [_cpu_pool.submit(launch, part) for part in range(1, parts)]


def run_in_parts(kernel, device, parts: int, launch) -> None:
    """launch(part) for part in range(parts), the parts past the first on worker threads (a Warp CPU
    launch releases the GIL while its kernel runs). A kernel's first launch on a device runs its parts
    one after the other, so that its module is loaded there by one thread only (Warp's module loading
    is not thread-safe)."""
    key = (kernel, str(device))  # Warp devices are not hashable
    if parts == 1 or key not in _launched_once:
        for part in range(parts):
            launch(part)
        _launched_once.add(key)
        return
    futures = _submit_parts(parts, launch)
    try:
        launch(0)
    finally:  # every part has finished writing before anything (an error included) leaves
        for future in futures:
            future.result()
