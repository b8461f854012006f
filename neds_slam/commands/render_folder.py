"""The output folder of `neds-slam render`: empty, or refused unless `--overwrite`.

A render into a folder used to replace a user's `color/000000.png` without asking, and a second render
with fewer views left the first one's later frames mixed in with the new ones. Now the folder is marked
(`.neds-render.json`: what was rendered, and whether it finished); a render into a non-empty folder is
refused unless `--overwrite`, which removes every frame file (`NNNNNN.png` in color/, depth/, semantic/,
features/) so that none of the old stays beside the new.

An interrupted `render --overwrite` had already removed the old render. The frames are now rendered into a
hidden folder beside the output (`.<name>.partial-<pid>`, `staged`), and the old frames are replaced by the
new only once every view is written; an interrupted or failed render leaves the old one as it was (and its
staging folder is removed, or, after a SIGKILL, by the next render into the same folder).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from neds_slam.common.errors import OutputError, UserError
from neds_slam.common.outputs import FolderClaim, staging_folder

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

    @contextlib.contextmanager
    def staged(self, made_from: dict) -> Iterator[Path]:
        """Yield a fresh staging folder to render into; on success the render replaces the folder's frames
        (`publish`), on any error or interrupt the staging folder goes and the output is as it was."""
        made_root = not self.root.exists()
        # Beside the output's target (a link's), on the same file system, so the frames move in by rename;
        # those of renders killed outright are removed.
        staging = staging_folder(self.root.resolve())
        self.root.mkdir(parents=True, exist_ok=True)  # a --video inside it is written there directly
        try:
            try:
                yield staging
            except (UserError, OSError) as error:  # a full disk: name the user's folder, not the hidden one
                renamed = _renamed(error, staging, self.root)
                if renamed is error:
                    raise
                raise renamed from error
            self.publish(staging, made_from)
        except BaseException:
            if made_root:
                with contextlib.suppress(OSError):
                    self.root.rmdir()  # only while still empty: what was not there before is not left
            raise
        finally:
            shutil.rmtree(staging, ignore_errors=True)

    def publish(self, staging: Path, made_from: dict) -> None:
        """Put the render in `staging` in place of the folder's frames (allowed by `claim`), marked complete.

        An empty output folder is replaced by the staging folder in one rename. Otherwise the
        marker says "unfinished" while the old frames are removed and the new moved in (renames only)."""
        self.made_from = made_from
        if not self.root.is_symlink() and not any(self.root.iterdir()):  # a link to a folder stays a link
            self.found.write_marker({**made_from, "complete": True}, staging)
            os.replace(staging, self.root)  # onto an empty folder too (rename(2) replaces an empty directory)
            return
        self.found.write_marker({**made_from, "complete": False})
        for path in self.frame_files():
            path.unlink()
        for sub in FRAME_FOLDERS:
            if (staging / sub).is_dir():
                (self.root / sub).mkdir(exist_ok=True)
                for path in (staging / sub).iterdir():
                    os.replace(path, self.root / sub / path.name)
        self.finish()

    def finish(self) -> None:
        """Mark the render complete."""
        self.found.write_marker({**(self.made_from or {}), "complete": True})


def _renamed(error: Exception, staging: Path, root: Path) -> Exception:
    """`error` with the staging folder's path in its message (or file name) replaced by the output's."""
    if isinstance(error, OSError) and error.filename is not None and str(staging) in str(error.filename):
        return type(error)(error.errno, error.strerror, str(error.filename).replace(str(staging), str(root)))
    if isinstance(error, UserError) and str(staging) in str(error):
        return type(error)(str(error).replace(str(staging), str(root)))
    return error
