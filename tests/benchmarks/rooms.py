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


#: semantic_quality.py's GT check made quick: few iterations, two SCFF steps, no final refinement.
QUICK_SEMANTIC_RUN = ["--check", "gt", "--size", "32x24", "--frames", "3", "--set", "semantics.scff_iterations=2",
                      "--set", "tracking.iterations=3", "--set", "mapping.iterations=3", "--set", "mapping.final_iterations=0"]


@functools.lru_cache(maxsize=None)
def semantic_run() -> Path:
    """The folder of one finished semantic run of the small room (semantic_quality.py's GT check, quick),
    with its results record under records/. Read-only for tests."""
    import semantic_quality  # benchmarks/semantic_quality.py (conftest puts benchmarks/ on sys.path)

    folder = Path(tempfile.mkdtemp(prefix="bench_semantic_"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    assert semantic_quality.main([str(folder), *QUICK_SEMANTIC_RUN, "--record", str(folder / "records")]) == 0
    return folder
