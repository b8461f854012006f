"""Atomic file replacement for exports: write to a temporary name in the destination folder, then rename.

A failed or interrupted export therefore leaves the previous file (if any) untouched and no half-written file
under the destination name. The temporary name keeps the destination's extension because some writers (USD's
`Sdf.Layer.Export`, OpenCV's `imwrite`) choose the file format from it.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

from neds_slam.export.errors import ExportError
from neds_slam.common.files import current_umask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to `path`; on normal exit rename it onto `path`, on error delete it.

    Args:
        path: the destination file. Its folder must exist and be writable.

    Raises:
        ExportError: the destination folder is missing or not writable (the message names `path`).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        what = "is a file, not a folder" if folder.exists() else "does not exist"
        raise ExportError(f"{path}: cannot write, folder {folder} {what}")
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=folder)
    except OSError as error:
        raise ExportError(f"{path}: cannot write into {folder}: {error.strerror or error}") from error
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if not tmp.exists() or tmp.stat().st_size == 0:
            raise ExportError(f"{path}: the writer produced no data")
        os.chmod(tmp, 0o666 & ~current_umask())  # mkstemp's 0600 would outlive the rename
        os.replace(tmp, path)
    except OSError as error:  # a full disk, a quota: named by the user's path, never the temporary one
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise write_failure(path, error.strerror or str(error)) from error
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_failure(path: str | os.PathLike, reason: str) -> ExportError:
    """The error of an export that could not be written: `PATH: cannot write: <reason>` (PLY and USD alike)."""
    return ExportError(f"{path}: cannot write: {reason}")


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Atomically write `data` to `path` (fsynced before the rename) and return `path` as a Path."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    return Path(path)
