"""A user's own RGB-D camera recordings.

```
<root>/rgb/<name>.(png|jpg)      color images
<root>/depth/<name>.png          16-bit depth images, the same sorted names (suffixes may differ)
<root>/camera.yaml               fx, fy, cx, cy, width, height, depth_scale (the depth camera's), and an
                                 optional `color:` block for a colour camera apart from it (see below)
<root>/groundtruth.txt           optional TUM format, one line per frame in frame order (world_from_camera)
<root>/semantic/<name>.png       optional class-id images, the same names
```
Timestamps come from groundtruth.txt when present, else from the file names when they are all numbers
(seconds), else index / 30.

A sensor whose colour camera is not its depth camera (a raw Kinect v1 recording) describes the colour
camera in camera.yaml, and its colour is registered to the depth camera's pixels on loading
(`neds_slam.datasets.registration`):
```
color:
  fx: 526.5                           # at the colour images' size
  fy: 522.84
  cx: 319.55
  cy: 240.0
  translation_m: [-0.0226, 0.0, 0.0]  # optional: t of colour_from_depth; `rotation` (9 numbers) optional
```
Semantic labels then label the colour images, and are registered with them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from neds_slam.datasets.base import FrameFilesDataset
from neds_slam.datasets.camera import read_camera_yaml, read_color_camera
from neds_slam.datasets.config import DatasetConfig
from neds_slam.datasets.errors import DatasetError
from neds_slam.datasets.files import image_files, read_num_classes, require_dir
from neds_slam.datasets.tum import read_tum_groundtruth

FRAMES_PER_SECOND = 30.0


def _matching_files(folder: Path, reference: list[Path], what: str) -> list[Path]:
    files = image_files(folder)
    if len(files) != len(reference):
        raise DatasetError(folder, f"{len(files)} {what} images but {len(reference)} color images in rgb/")
    for ref, path in zip(reference, files):
        if ref.stem != path.stem:
            raise DatasetError(path, f"{what} file name does not match color file {ref.name} (same sorted names needed)")
    return files


def _timestamps_from_names(files: list[Path]) -> list[float] | None:
    try:
        return [float(p.stem) for p in files]
    except ValueError:
        return None


class OwnCameraDataset(FrameFilesDataset):
    """Recordings from a user's camera; see the module docstring for the files."""

    layout = "own"

    def __init__(self, root: str | Path, config: DatasetConfig | None = None) -> None:
        root = Path(root)
        config = config or DatasetConfig()
        camera = read_camera_yaml(root / "camera.yaml")
        self._color_files = image_files(require_dir(root / "rgb", "color images"))
        if not self._color_files:
            raise DatasetError(root / "rgb", "empty sequence: no .png/.jpg images")
        self._depth_files = _matching_files(require_dir(root / "depth", "16-bit depth images"), self._color_files, "depth")
        semantic_dir = root / "semantic"
        self._label_files = _matching_files(semantic_dir, self._color_files, "semantic") if semantic_dir.is_dir() else None
        self._poses: list[np.ndarray | None] = [None] * len(self._color_files)
        self._timestamps = _timestamps_from_names(self._color_files) or [i / FRAMES_PER_SECOND for i in range(len(self._color_files))]
        groundtruth = root / "groundtruth.txt"
        if groundtruth.is_file():
            times, poses = read_tum_groundtruth(groundtruth)
            if len(times) != len(self._color_files):
                raise DatasetError(groundtruth, f"{len(times)} poses for {len(self._color_files)} frames (one line per frame needed)")
            self._poses = list(poses)
            self._timestamps = [float(t) for t in times]
        super().__init__(
            root, config, native_K=camera.K, native_size=(camera.width, camera.height), depth_scale=camera.depth_scale,
            has_poses=groundtruth.is_file(), has_semantics=self._label_files is not None,
            num_classes=read_num_classes(root / "classes.json"), color_camera=read_color_camera(root / "camera.yaml"),
        )
