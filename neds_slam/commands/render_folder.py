"""The output folder of `neds-slam render`: empty, or refused unless `--overwrite`.

A render into a folder used to replace a user's `color/000000.png` without asking, and a second render
with fewer views left the first one's later frames mixed in with the new ones. Now the folder is marked
(`.neds-render.json`: what was rendered, and whether it finished); a render into a non-empty folder is
refused unless `--overwrite`, which first removes every frame file (`NNNNNN.png` in color/, depth/,
semantic/, features/) so that none of the old stays beside the new.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from neds_slam.common.errors import OutputError
from neds_slam.common.outputs import FolderClaim

MARKER = ".neds-render.json"
FRAME_FOLDERS = ("color", "depth", "semantic", "features")
_FRAME_NAME = re.compile(r"\d{6}\.png")


@dataclass
class RenderFolder:
    """A render's output folder, checked by `claim`; `start` and `finish` bracket the writing."""

    root: Path
    found: FolderClaim
    made_from: dict | None = None

    @classmethod
    def claim(cls, root: Path, *, overwrite: bool) -> "RenderFolder":
        """Check that a render may write into `root` (nothing is changed yet).

        Raises:
            OutputError: `root` holds a render, or other files, and `overwrite` is off.
        """
        found = FolderClaim.of(root, MARKER)
        if found.own and not overwrite:
            state = "a render" if found.saved.get("complete") else "an unfinished render"
            raise OutputError(f"{root}: holds {state} ({found.saved.get('views')} views, trajectory "
                              f"{found.saved.get('trajectory')}); --overwrite replaces it, or choose another --out")
        found.refuse_other("a render's folder", overwrite)
        return cls(Path(root), found)

    def frame_files(self) -> list[Path]:
        """The frame files in the folder (a previous render's, or files named like them)."""
        return [p for sub in FRAME_FOLDERS if (self.root / sub).is_dir()
                for p in (self.root / sub).iterdir() if _FRAME_NAME.fullmatch(p.name)]

    def start(self, made_from: dict) -> None:
        """Remove the frames there (allowed by `claim`), then mark the folder as this unfinished render."""
        if self.found.entries:
            for path in self.frame_files():
                path.unlink()
        self.root.mkdir(parents=True, exist_ok=True)
        self.made_from = made_from
        self.found.write_marker({**made_from, "complete": False})

    def finish(self) -> None:
        """Mark the render complete."""
        self.found.write_marker({**(self.made_from or {}), "complete": True})
