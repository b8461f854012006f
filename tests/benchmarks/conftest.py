"""benchmarks/ on sys.path, as it is for a script run from there, so tests import `toolkit` as the scripts do."""

import sys
from pathlib import Path

_BENCHMARKS = str(Path(__file__).resolve().parents[2] / "benchmarks")
if _BENCHMARKS not in sys.path:
    sys.path.insert(0, _BENCHMARKS)
