"""Finding a layout's files: required folders and frame files sorted by their frame number."""

from __future__ import annotations

import re
from pathlib import Path

from neds_slam.datasets.errors import DatasetError, DatasetFileNotFoundError
from neds_slam.common.text_files import decode_text
from neds_slam.common.text_files import parse_json

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png")
_LAST_NUMBER = re.compile(r"(\d+)(?!.*\d)")


def require_dir(path: Path, what: str) -> Path:
    """Return `path` if it is a folder, else raise naming it and what it should hold."""
    if not path.is_dir():
        raise DatasetFileNotFoundError(path, f"folder not found (expected {what})")
    return path


def require_file(path: Path, what: str) -> Path:
    """Return `path` if it is a file, else raise naming it and what it should hold."""
    if not path.is_file():
        raise DatasetFileNotFoundError(path, f"file not found (expected {what})")
    return path


def read_dataset_text(path: Path) -> str:
    """The UTF-8 text of a dataset's text file (camera.yaml, traj.txt, rgb.txt, ...).

    Raises:
        DatasetError: it is not UTF-8 text (UTF-16, binary, Latin-1), naming the file and the line.
    """
    try:
        return decode_text(Path(path).read_bytes())
    except ValueError as error:
        raise DatasetError(path, str(error)) from None


def frame_number(path: Path) -> int:
    """The last integer in a file name: frame000012.jpg -> 12."""
    match = _LAST_NUMBER.search(path.stem)
    if match is None:
        raise DatasetError(path, "file name has no frame number")
    return int(match.group(1))


def numbered_files(folder: Path, prefix: str, suffixes: tuple[str, ...] = IMAGE_SUFFIXES) -> list[Path]:
    """Files `folder/<prefix><number><suffix>`, sorted by number; numbers must not repeat."""
    files = [
        p for p in folder.iterdir()
        if p.is_file() and p.name.startswith(prefix) and p.suffix.lower() in suffixes and p.stem[len(prefix):].lstrip("_").isdigit()
    ]
    files.sort(key=frame_number)
    numbers = [frame_number(p) for p in files]
    if len(set(numbers)) != len(numbers):
        raise DatasetError(folder, f"two files named {prefix}* share a frame number")
    return files


def image_files(folder: Path) -> list[Path]:
    """Image files in `folder`, sorted by name (numerically when every name is a number)."""
    files = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES]
    if files and all(_is_number(p.stem) for p in files):
        return sorted(files, key=lambda p: float(p.stem))
    return sorted(files, key=lambda p: p.name)


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


#: Class ids a classes.json may hold: below semantics.num_classes' upper bound (configs/ranges.py).
MAX_CLASSES = 65536


def read_num_classes(path: Path) -> int | None:
    """Number of class ids (max id + 1) from a classes.json mapping id -> name, or None if absent."""
    if not path.is_file():
        return None
    try:
        data = parse_json(read_dataset_text(path))
        if not isinstance(data, dict):  # a list [1, 2] read its items as ids
            raise TypeError
        ids = [int(key) for key in data]
    except (ValueError, TypeError, AttributeError):
        raise DatasetError(path, "expected a JSON object mapping integer class ids to names") from None
    if not ids or min(ids) < 0:
        raise DatasetError(path, "class ids must be non-negative and at least one must be given")
    if max(ids) >= MAX_CLASSES:  # an id of 10^8 made a palette of 10^8 colours before anything said so
        raise DatasetError(path, f"class id {max(ids)} is out of range; ids must be below {MAX_CLASSES} "
                                 "(semantics.num_classes' bound)")
    return max(ids) + 1
