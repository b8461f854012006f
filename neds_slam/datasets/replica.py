"""Replica in the NICE-SLAM layout, and the synthetic scene that is written in it.

```
<root>/results/frame000000.jpg ...   color (.png also accepted)
<root>/results/depth000000.png ...   16-bit depth, 6553.5 units per metre
<root>/traj.txt                      one world_from_camera per line, 16 numbers row-major, OpenCV axes
<root>/semantic_class/semantic_class_*.png  optional labels (Semantic-NeRF's Replica renders, one per
                                     frame), or semantic_ids/semantic_id*.png (SGS-SLAM layout),
                                     results/semantic*.png, or semantic/semantic*.png (the synthetic scene)
<root>/camera.yaml                   optional intrinsics (else the Replica renders': 1200x680, f = 600)
<root>/classes.json                  optional class id -> name
```
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from neds_slam.datasets.base import FrameFilesDataset
from neds_slam.datasets.camera import CameraIntrinsics, read_camera_yaml
from neds_slam.datasets.config import DatasetConfig
from neds_slam.datasets.errors import DatasetError
from neds_slam.datasets.files import numbered_files, read_dataset_text, read_num_classes, require_dir, require_file
from neds_slam.datasets.image_io import image_size
from neds_slam.datasets.poses import check_rigid

REPLICA_CAMERA = CameraIntrinsics(fx=600.0, fy=600.0, cx=599.5, cy=339.5, width=1200, height=680, depth_scale=6553.5)
FRAMES_PER_SECOND = 30.0
# Where semantic label images may live, as (folder, file prefix), first match wins.
SEMANTIC_LOCATIONS = (("semantic_class", "semantic_class"), ("semantic_ids", "semantic_id"), ("results", "semantic"),
                      ("semantic", "semantic"))


class ReplicaDataset(FrameFilesDataset):
    """A Replica sequence (NICE-SLAM layout); see the module docstring for the files."""

    layout = "replica"

    def __init__(self, root: str | Path, config: DatasetConfig | None = None) -> None:
        root = Path(root)
        config = config or DatasetConfig()
        results = require_dir(root / "results", "results/frame*.jpg and results/depth*.png")
        self._color_files = numbered_files(results, "frame")
        self._depth_files = numbered_files(results, "depth", (".png",))
        if not self._color_files:
            raise DatasetError(results, "empty sequence: no frame*.jpg or frame*.png files")
        if len(self._color_files) != len(self._depth_files):
            raise DatasetError(results, f"{len(self._color_files)} color frames but {len(self._depth_files)} depth frames")
        self._label_files = self._find_semantics(root, len(self._color_files))
        self._timestamps = [index / FRAMES_PER_SECOND for index in range(len(self._color_files))]
        self._poses = read_replica_trajectory(require_file(root / "traj.txt", "one 4x4 pose per line"))
        if len(self._poses) != len(self._color_files):
            raise DatasetError(root / "traj.txt", f"{len(self._poses)} poses for {len(self._color_files)} frames")
        camera = self._camera(root, config)
        super().__init__(
            root, config, native_K=camera.K, native_size=(camera.width, camera.height),
            depth_scale=camera.depth_scale, has_poses=True, has_semantics=self._label_files is not None,
            num_classes=read_num_classes(root / "classes.json"),
        )

    def _camera(self, root: Path, config: DatasetConfig) -> CameraIntrinsics:
        camera_file = root / "camera.yaml"
        camera = read_camera_yaml(camera_file) if camera_file.is_file() else REPLICA_CAMERA
        size = image_size(self._color_files[0])
        overridden = None not in (config.fx, config.fy, config.cx, config.cy)
        if size != (camera.width, camera.height) and not overridden:
            source = camera_file if camera_file.is_file() else "the Replica default (1200x680)"
            raise DatasetError(
                self._color_files[0],
                f"image is {size[0]}x{size[1]} but the intrinsics ({source}) are for {camera.width}x{camera.height};"
                " add a camera.yaml or override fx, fy, cx, cy",
            )
        return CameraIntrinsics(camera.fx, camera.fy, camera.cx, camera.cy, size[0], size[1], camera.depth_scale)

    @staticmethod
    def _find_semantics(root: Path, count: int) -> list[Path] | None:
        for folder, prefix in SEMANTIC_LOCATIONS:
            if (root / folder).is_dir():
                files = numbered_files(root / folder, prefix, (".png",))
                if files:
                    if len(files) != count:
                        raise DatasetError(root / folder, f"{len(files)} semantic images for {count} frames")
                    return files
        return None


class SyntheticDataset(ReplicaDataset):
    """The built-in synthetic room: the Replica layout plus camera.yaml, semantic/ and classes.json."""

    layout = "synthetic"

    def __init__(self, root: str | Path, config: DatasetConfig | None = None) -> None:
        require_file(Path(root) / "camera.yaml", "the synthetic scene's intrinsics")
        require_file(Path(root) / "classes.json", "the synthetic scene's class names")
        super().__init__(root, config)


def read_replica_trajectory(path: Path) -> np.ndarray:
    """Parse traj.txt: one row-major 4x4 world_from_camera (OpenCV axes) per non-empty line.

    Returns:
        float64 [N, 4, 4].
    """
    poses = []
    for line_number, line in enumerate(read_dataset_text(path).splitlines(), start=1):
        if not line.strip():
            continue
        try:
            values = [float(v) for v in line.split()]
        except ValueError:
            raise DatasetError(path, f"line {line_number}: not 16 numbers") from None
        if len(values) != 16:
            raise DatasetError(path, f"line {line_number}: expected 16 numbers, got {len(values)}")
        poses.append(check_rigid(np.array(values).reshape(4, 4), path, f"line {line_number}"))
    return np.array(poses, dtype=np.float64).reshape(-1, 4, 4)
