"""The errors every loader raises, so callers can catch bad input in one place."""

from __future__ import annotations

from pathlib import Path

from neds_slam.common.errors import UserError


class DatasetError(UserError, ValueError):
    """A dataset file or folder is malformed; the message names the file and what is wrong."""

    def __init__(self, path: str | Path | None, problem: str) -> None:
        self.path = None if path is None else Path(path)
        self.problem = problem
        super().__init__(problem if path is None else f"{path}: {problem}")

    def __reduce__(self):
        # Rebuilt from (path, problem), not from the message: errors cross process boundaries (ablation
        # workers) by pickling, and the default would call __init__ with the message alone.
        return _rebuild, (type(self), self.path, self.problem)


class DatasetFileNotFoundError(DatasetError, FileNotFoundError):
    """A file or folder the layout needs does not exist."""

    def __init__(self, path: str | Path, what: str = "not found") -> None:
        DatasetError.__init__(self, path, what)


def _rebuild(cls: type, path: Path | None, problem: str) -> DatasetError:
    return cls(path, problem)  # both classes take (path, problem)
