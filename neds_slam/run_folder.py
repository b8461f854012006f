"""The run folder: its file names and atomic writes (temporary file in the same folder, then os.replace).

Every file a run writes goes through these helpers, so a run killed at any moment leaves each file either
at its previous complete version or at its new complete version, never half-written.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch


@dataclass(frozen=True)
class RunFolder:
    """Paths of the files in one run folder (`root`)."""

    root: Path

    @property
    def config(self) -> Path:
        return self.root / "config.yaml"

    @property
    def intrinsics(self) -> Path:
        return self.root / "intrinsics.json"

    @property
    def trajectory_est(self) -> Path:
        return self.root / "trajectory_est.txt"

    @property
    def trajectory_gt(self) -> Path:
        return self.root / "trajectory_gt.txt"

    @property
    def map(self) -> Path:
        return self.root / "map.pt"

    @property
    def semantics(self) -> Path:
        """The decoder's weights and the class names (neds_slam.semantics.SavedSemantics)."""
        return self.root / "semantics.pt"

    @property
    def metrics(self) -> Path:
        return self.root / "metrics.json"

    @property
    def checkpoint(self) -> Path:
        return self.root / "checkpoint.pt"

    @property
    def trajectory_plot(self) -> Path:
        return self.root / "trajectory.png"

    @property
    def error_plot(self) -> Path:
        return self.root / "ate_per_frame.png"

    @property
    def render_grid(self) -> Path:
        return self.root / "renders.png"

    @property
    def timings(self) -> Path:
        return self.root / "timings.csv"

    @property
    def log(self) -> Path:
        return self.root / "log.txt"

    def create(self) -> "RunFolder":
        """Make the folder (and parents) if missing; returns self."""
        self.root.mkdir(parents=True, exist_ok=True)
        return self


def atomic_write(path: str | os.PathLike, write: Callable[[io.BufferedWriter], None]) -> Path:
    """Call `write(file)` on a temporary file next to `path`, fsync it, then rename it onto `path`.

    Args:
        path: destination file; its folder must exist.
        write: writes the whole content to the binary file object it is given.

    Returns:
        `path` as a Path.
    """
    path = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, path)
    except BaseException:
        if os.path.exists(tmp_name):
            os.unlink(tmp_name)
        raise
    return path


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Atomically write `data` to `path`."""
    return atomic_write(path, lambda f: f.write(data))


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Atomically write `text` (UTF-8) to `path`."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Atomically write `obj` as indented JSON (NaN/inf become null, since JSON has neither)."""
    return write_text(path, json.dumps(_json_safe(obj), indent=2, sort_keys=False) + "\n")


def torch_save(path: str | os.PathLike, obj: Any) -> Path:
    """Atomically `torch.save` `obj` to `path`."""
    return atomic_write(path, lambda f: torch.save(obj, f))


def save_figure(path: str | os.PathLike, figure) -> Path:
    """Atomically save a matplotlib figure as PNG."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    return write_bytes(path, buffer.getvalue())


def write_intrinsics(path: str | os.PathLike, K: np.ndarray, width: int, height: int) -> Path:
    """Write `intrinsics.json` = {width, height, fx, fy, cx, cy} of the camera the map is rendered with.

    Args:
        K: [3, 3] pinhole intrinsics in pixels.
        width, height: image size in pixels.
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K: expected shape [3, 3], got {list(K.shape)}")
    return write_json(path, {"width": int(width), "height": int(height), "fx": float(K[0, 0]),
                             "fy": float(K[1, 1]), "cx": float(K[0, 2]), "cy": float(K[1, 2])})


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        return value if np.isfinite(value) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    return obj
