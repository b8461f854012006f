"""Reading the user's text files (configs, camera.yaml, trajectories, lists, sweep specs) as UTF-8, with an
error that names the file instead of a UnicodeDecodeError traceback.

Every text file the package reads goes through `read_text`: a Latin-1 comment, a UTF-16 file from a
Windows editor or a binary file given by mistake is one `TextFileError`, `<file>: <what it is>; save it
as UTF-8`. A UTF-8 byte-order mark is accepted (and dropped).
"""

from __future__ import annotations

import codecs
import os
from pathlib import Path

from neds_slam.common.errors import UserError


class TextFileError(UserError, ValueError):
    """A file that should be UTF-8 text is not; the message names the file and where it stops being text."""

    def __init__(self, path: str | os.PathLike, problem: str) -> None:
        self.path = Path(path)
        self.problem = problem
        super().__init__(f"{path}: {problem}")

    def __reduce__(self):
        # Errors cross process boundaries (sweep and ablation workers) by pickling: rebuild from both parts.
        return type(self), (self.path, self.problem)


def decode_text(data: bytes) -> str:
    """`data` decoded as UTF-8 (a leading byte-order mark dropped).

    Raises:
        ValueError: what the bytes are instead (UTF-16, binary, or another 8-bit encoding, with the line
            of the first byte that is not UTF-8).
    """
    if data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        raise ValueError("UTF-16 text, not UTF-8; save it as UTF-8")
    if b"\0" in data:
        line = data[: data.index(b"\0")].count(b"\n") + 1
        raise ValueError(f"a binary file, not text (a NUL byte on line {line})")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise ValueError(f"not UTF-8 text (byte 0x{data[error.start]:02x} on line {line}, perhaps Latin-1); "
                         "save it as UTF-8") from None


def read_text(path: str | os.PathLike) -> str:
    """The UTF-8 text of the file at `path`.

    Raises:
        TextFileError: the file is not UTF-8 text (see `decode_text`).
        OSError: it cannot be read (missing, a folder, no permission).
    """
    data = Path(path).read_bytes()
    try:
        return decode_text(data)
    except ValueError as error:
        raise TextFileError(path, str(error)) from None


def parse_json(text: str):
    """`json.loads(text)`, with JSON nested too deeply for Python's parser (a file of 100000 `[`) raised
    as the JSONDecodeError every caller already reports with its file's name, not a RecursionError."""
    import json

    try:
        return json.loads(text)
    except RecursionError:
        raise json.JSONDecodeError("nested too deeply to read", text, 0) from None
