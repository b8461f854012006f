"""Per-frame files beside a dataset's frames (semantic_pred/, features/, instance/), found by frame index.

Each file's name ends in the frame's index in the full sequence (`Frame.index`, 0-based, before range and
stride): `000012.png`, `frame000012.png` and `pred_12.png` all belong to frame 12. Every frame the run will
read must have its file; that is checked when the folder is opened, before any frame is processed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

from neds_slam.datasets.errors import DatasetError, DatasetFileNotFoundError
from neds_slam.datasets.files import frame_number


class PerFrameFiles:
    """The files of `folder` with one of `suffixes`, keyed by the frame index in their names.

    Args:
        folder: the folder (it must exist).
        suffixes: accepted file suffixes, lower case with the dot.
        what: what the folder holds, for error messages.
        indices: the source frame indices that must each have a file.
    """

    def __init__(self, folder: Path, suffixes: tuple[str, ...], what: str, indices: Iterable[int]):
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise DatasetFileNotFoundError(self.folder, f"folder not found (expected {what})")
        self._files: dict[int, Path] = {}
        for path in sorted(self.folder.iterdir()):
            if not path.is_file() or path.suffix.lower() not in suffixes:
                continue
            number = frame_number(path)
            if number in self._files:
                raise DatasetError(self.folder, f"{self._files[number].name} and {path.name} both belong to frame {number}")
            self._files[number] = path
        missing = [i for i in indices if i not in self._files]
        if missing:
            shown = ", ".join(str(i) for i in missing[:5]) + (" ..." if len(missing) > 5 else "")
            raise DatasetFileNotFoundError(self.folder, f"no {'/'.join(suffixes)} file for frame(s) {shown} "
                                                        f"({len(missing)} missing; expected {what})")

    def path(self, index: int) -> Path:
        """The file of source frame `index`."""
        try:
            return self._files[index]
        except KeyError:
            raise DatasetFileNotFoundError(self.folder, f"no file for frame {index}") from None
