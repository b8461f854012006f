"""Running one launch as several parts on CPU threads (Warp's CPU kernels run on one thread each)."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

_launched_once: set = set()
_cpu_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()
"""Guards the pool's replacement: two rendering threads may ask for a larger pool at once."""


def _pool(workers: int) -> ThreadPoolExecutor:
    """The shared pool, with at least `workers` threads (an older, smaller one finishes its tasks)."""
    global _cpu_pool
    with _pool_lock:
        if _cpu_pool is None or _cpu_pool._max_workers < workers:
            if _cpu_pool is not None:
                _cpu_pool.shutdown(wait=False)
            _cpu_pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="wsplat-cpu")
        return _cpu_pool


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
    pool = _pool(parts - 1)
    futures = [pool.submit(launch, part) for part in range(1, parts)]
    try:
        launch(0)
    finally:  # every part has finished writing before anything (an error included) leaves
        for future in futures:
            future.result()
