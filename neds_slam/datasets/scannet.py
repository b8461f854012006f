"""ScanNet as exported by its SensReader.

```
<root>/color/<i>.jpg                     1296x968 color, resized here to the depth size
<root>/depth/<i>.png                     640x480 16-bit depth, 1000 units per metre
<root>/pose/<i>.txt                      4x4 world_from_camera (camera-to-world, OpenCV axes); lost
                                         tracking is written as inf: such frames are kept, pose_valid False
<root>/intrinsic/intrinsic_depth.txt     4x4 (or 3x3) intrinsics of the depth image: the frames' K
<root>/intrinsic/intrinsic_color.txt     4x4 intrinsics of the color image (checked, not used)
<root>/label-filt/<i>.png                optional ScanNet label ids, resized (nearest) to the depth size
scannetv2-labels.combined.tsv            optional, in <root> or its parent: ScanNet ids are mapped to the 40
                                         NYU40 classes (ids 1-40, 0 = unlabeled or unmapped, 41 classes)
```
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from neds_slam.datasets.base import FrameFilesDataset, FrameImages
from neds_slam.datasets.config import DatasetConfig
from neds_slam.datasets.errors import DatasetError
from neds_slam.datasets.files import numbered_files, read_dataset_text, require_dir, require_file
from neds_slam.datasets.image_io import image_size, read_color, read_depth_raw, read_labels, resize_area, resize_nearest
from neds_slam.datasets.poses import check_rigid, read_matrix_file

SCANNET_DEPTH_SCALE = 1000.0
LABEL_MAP_FILE = "scannetv2-labels.combined.tsv"
NYU40_CLASSES = 41  # 0 = unlabeled, 1-40 the NYU40 classes
FRAMES_PER_SECOND = 30.0


def read_intrinsics_file(path: Path) -> np.ndarray:
    """The [3, 3] pinhole part of a ScanNet 4x4 (or 3x3) intrinsics text file."""
    matrix = read_matrix_file(path)
    if matrix.shape not in ((3, 3), (4, 4)) or not np.all(np.isfinite(matrix)):
        raise DatasetError(path, f"expected a finite 3x3 or 4x4 intrinsics matrix, got shape {matrix.shape}")
    K = matrix[:3, :3]
    if K[0, 0] <= 0 or K[1, 1] <= 0 or K[2, 2] != 1:
        raise DatasetError(path, "not a pinhole intrinsics matrix (need fx, fy > 0 and K[2, 2] = 1)")
    return K


def read_nyu40_map(path: Path) -> tuple[np.ndarray, dict[int, str]]:
    """ScanNet's label table: a lookup int64 [max id + 1] from ScanNet ids to NYU40 ids (0 where a row
    has none), and the NYU40 class names by id.

    Reads the tab-separated columns `id`, `nyu40id` and `nyu40class` by their header names."""
    lines = [line.split("\t") for line in read_dataset_text(path).splitlines() if line.strip()]
    if not lines:
        raise DatasetError(path, "empty label table")
    header = [h.strip() for h in lines[0]]
    try:
        col_id, col_nyu, col_name = header.index("id"), header.index("nyu40id"), header.index("nyu40class")
    except ValueError:
        raise DatasetError(path, "expected the columns id, nyu40id and nyu40class in the header") from None
    pairs, names = [], {0: "unlabeled"}
    for number, row in enumerate(lines[1:], start=2):
        try:
            raw, nyu = int(row[col_id]), int(row[col_nyu]) if row[col_nyu].strip() else 0
        except (ValueError, IndexError):
            raise DatasetError(path, f"line {number}: id and nyu40id must be integers") from None
        if not 0 <= nyu < NYU40_CLASSES:
            raise DatasetError(path, f"line {number}: nyu40id {nyu} is not in 0..40")
        pairs.append((raw, nyu))
        if nyu:
            names[nyu] = row[col_name].strip()
    lookup = np.zeros(max(raw for raw, _ in pairs) + 1 if pairs else 1, np.int64)
    for raw, nyu in pairs:
        lookup[raw] = nyu
    return lookup, names


def read_scannet_pose(path: Path) -> np.ndarray | None:
    """A ScanNet pose file: world_from_camera float64 [4, 4], or None for the inf of lost tracking."""
    matrix = read_matrix_file(path)
    if matrix.shape != (4, 4):
        raise DatasetError(path, f"expected a 4x4 pose, got shape {matrix.shape}")
    if np.any(np.isinf(matrix)) and not np.any(np.isnan(matrix)):
        return None
    return check_rigid(matrix, path, "pose")


class ScanNetDataset(FrameFilesDataset):
    """A ScanNet scene; see the module docstring for the files."""

    layout = "scannet"

    def __init__(self, root: str | Path, config: DatasetConfig | None = None) -> None:
        root = Path(root)
        config = config or DatasetConfig()
        if config.color_camera is not None:
            # Its colour is resized to the depth size on reading (its intrinsic/ files hold both cameras'),
            # so a colour camera given at the colour's native size would be applied at the wrong size.
            raise DatasetError(root, "dataset.color_camera: not supported for ScanNet, whose colour is resized to "
                                     "the depth images on reading; its colour and depth are registered already")
        self._color_files = numbered_files(require_dir(root / "color", "color/<i>.jpg"), "")
        self._depth_files = numbered_files(require_dir(root / "depth", "depth/<i>.png"), "", (".png",))
        pose_files = numbered_files(require_dir(root / "pose", "pose/<i>.txt"), "", (".txt",))
        counts = {"color": len(self._color_files), "depth": len(self._depth_files), "pose": len(pose_files)}
        if not self._color_files:
            raise DatasetError(root / "color", "empty sequence: no color images")
        if len(set(counts.values())) != 1:
            raise DatasetError(root, "frame counts differ: " + ", ".join(f"{k}/ {v}" for k, v in counts.items()))
        self._label_files = self._find_labels(root, len(self._color_files))
        self._nyu40 = None
        table = next((p for p in (root / LABEL_MAP_FILE, root.parent / LABEL_MAP_FILE) if p.is_file()), None)
        if self._label_files is not None and table is not None:
            self._nyu40, self.class_names = read_nyu40_map(table)
        self._poses = [read_scannet_pose(p) for p in pose_files]
        self._timestamps = [index / FRAMES_PER_SECOND for index in range(len(self._color_files))]
        K = read_intrinsics_file(require_file(root / "intrinsic" / "intrinsic_depth.txt", "the depth intrinsics"))
        read_intrinsics_file(require_file(root / "intrinsic" / "intrinsic_color.txt", "the color intrinsics"))
        super().__init__(
            root, config, native_K=K, native_size=image_size(self._depth_files[0]), depth_scale=SCANNET_DEPTH_SCALE,
            has_poses=True, has_semantics=self._label_files is not None,
            num_classes=NYU40_CLASSES if self._nyu40 is not None else None,
        )

    @staticmethod
    def _find_labels(root: Path, count: int) -> list[Path] | None:
        folder = root / "label-filt"
        if not folder.is_dir():
            return None
        files = numbered_files(folder, "", (".png",))
        if len(files) != count:
            raise DatasetError(folder, f"{len(files)} label images for {count} frames")
        return files

    def _read_images(self, index: int) -> FrameImages:
        depth_raw = read_depth_raw(self._depth_files[index])
        height, width = depth_raw.shape
        # The color sensor has its own resolution; the frames live at the depth resolution.
        color = read_color(self._color_files[index])
        if abs(color.shape[1] / color.shape[0] - width / height) > 0.02 * width / height:
            raise DatasetError(
                self._color_files[index],
                f"color is {color.shape[1]}x{color.shape[0]}, not the aspect ratio of the {width}x{height} depth",
            )
        color = resize_area(color, width, height)
        labels = None
        if self._label_files is not None:
            labels = resize_nearest(read_labels(self._label_files[index]), width, height)
            if self._nyu40 is not None:  # ScanNet ids the table does not list are unlabeled
                labels = np.where(labels < len(self._nyu40), self._nyu40[np.minimum(labels, len(self._nyu40) - 1)], 0)
        return FrameImages(
            color=color, depth_raw=depth_raw, semantics=labels, color_path=self._color_files[index],
            depth_path=self._depth_files[index], semantics_path=None if labels is None else self._label_files[index],
        )
