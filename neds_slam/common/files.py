"""Files written whole or not at all (a temporary file in the same folder, then os.replace), and folder
listings for messages.

Every file neds_slam writes goes through these helpers, so a process killed at any moment leaves each file
either at its previous complete version or at its new complete version, never half-written.
"""

from __future__ import annotations

import io
import json
import os
import re
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch


def describe_entries(entries: list[str]) -> str:
    """'3 entries: a, b, c' (the first three names of a folder listing, then '...')."""
    shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
    return f"{len(entries)} entries: {shown}"


def folder_entries(folder: Path) -> list[str]:
    """The sorted names in `folder` ([] when it is missing)."""
    return sorted(p.name for p in Path(folder).iterdir()) if Path(folder).is_dir() else []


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
        # mkstemp makes the file 0600; the result is an ordinary output and gets the user's umask.
        os.fchmod(fd, 0o666 & ~current_umask())
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, path)
    except BaseException as error:
        if os.path.exists(tmp_name):
            os.unlink(tmp_name)
        if isinstance(error, OSError) and error.filename in (None, tmp_name):
            # A failed write (a full disk) names no file, a failed rename the temporary one: the one-line
            # error must say which of the user's files it was.
            raise OSError(error.errno, error.strerror or str(error), str(path)) from error
        raise
    return path


def current_umask() -> int:
    """The process's file-creation mask (read by setting it and restoring it at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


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
    """Atomically `torch.save` `obj` to `path`.

    Serialised in memory first: torch.save writing to a file that hits a full disk raises a RuntimeError
    ("file write failed") that names no file and no reason; a plain write raises OSError(ENOSPC).
    """
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return write_bytes(path, buffer.getbuffer())


def torch_load_problem(error: BaseException) -> str:
    """What torch.load's error says is wrong with the file, in a few words (its own text runs to a dozen
    lines of advice to pass weights_only=False, which is not advice to give about a file nobody trusts)."""
    text = str(error)
    found = re.search(r"Unsupported global: (?:GLOBAL )?(\S+)", text)
    if "Weights only load failed" in text and found:
        return f"it holds Python objects, not only tensors (a {found.group(1)}): not a file neds-slam wrote"
    if "Weights only load failed" in text or "PytorchStreamReader" in text or isinstance(error, (KeyError, EOFError)) or "pickle" in type(error).__module__:
        return "not a torch file, or one cut short"
    first = next((line.strip() for line in text.splitlines() if line.strip()), type(error).__name__)
    return first.split(". ")[0][:120]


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
