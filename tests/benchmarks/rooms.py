"""One small synthetic room for the benchmark tests that read a dataset folder, written once per test process."""

import atexit
import functools
import shutil
import tempfile
from pathlib import Path

from neds_slam.datasets.synthetic import write_synthetic_scene


@functools.lru_cache(maxsize=None)
def tiny_room(frames: int = 6, width: int = 64, height: int = 48) -> Path:
    """The synthetic room (seed 0) at width x height: a dataset folder the benchmarks open. Read-only for tests."""
    folder = Path(tempfile.mkdtemp(prefix="bench_room_"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    return write_synthetic_scene(folder / "room", frames=frames, width=width, height=height, seed=0)
