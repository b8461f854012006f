"""TUM RGB-D: rgb.txt, depth.txt, groundtruth.txt, associated by timestamp.

```
<root>/rgb.txt          "timestamp rgb/<file>.png" per line, '#' comments
<root>/depth.txt        "timestamp depth/<file>.png", 16-bit depth at 5000 units per metre
<root>/groundtruth.txt  "timestamp tx ty tz qx qy qz qw": world_from_camera, optional
```
Color and depth images are paired one to one, closest in time first, within `max_time_difference_s`
(0.08 s), as TUM's associate.py does; unpaired colors are dropped. The pose of a frame is interpolated to its color timestamp (linear
translation, slerp rotation) between the two bracketing ground-truth samples; a frame outside the
ground-truth time span, or whose bracketing samples are more than MAX_POSE_GAP_S apart, has no pose.
The TUM camera frame is already x right, y down, z forward. Lens distortion is ignored, as usual.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from neds_slam.datasets.base import FrameFilesDataset
from neds_slam.datasets.config import DatasetConfig
from neds_slam.datasets.errors import DatasetError, DatasetFileNotFoundError
from neds_slam.datasets.files import read_dataset_text, require_file
from neds_slam.datasets.poses import check_rigid, quat_xyzw_from_rotation, slerp_xyzw, transform_from_translation_quat

TUM_DEPTH_SCALE = 5000.0
TUM_SIZE = (640, 480)
# Calibrated intrinsics published with the benchmark, per Freiburg camera (fx, fy, cx, cy).
TUM_INTRINSICS = {
    "freiburg1": (517.3, 516.5, 318.6, 255.3),
    "freiburg2": (520.9, 521.0, 325.1, 249.7),
    "freiburg3": (535.4, 539.2, 320.1, 247.6),
}
# Ground truth comes at 100 Hz; a longer gap means the motion-capture lost the camera.
MAX_POSE_GAP_S = 0.1


def camera_name_from_path(root: Path) -> str | None:
    """'freiburg1'..'freiburg3' from a sequence folder name like rgbd_dataset_freiburg1_desk or fr2_xyz."""
    match = re.search(r"(?:freiburg|fr)([123])", root.resolve().name.lower())
    return None if match is None else f"freiburg{match.group(1)}"


def read_tum_list(path: Path) -> tuple[np.ndarray, list[str]]:
    """Parse rgb.txt / depth.txt: (timestamps float64 [N] seconds, relative file names)."""
    timestamps, names = [], []
    for line_number, line in enumerate(read_dataset_text(path).splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        try:
            if len(parts) != 2:
                raise ValueError
            timestamps.append(float(parts[0]))
        except ValueError:
            raise DatasetError(path, f"line {line_number}: expected 'timestamp filename'") from None
        names.append(parts[1])
    return np.array(timestamps, dtype=np.float64), names


def read_tum_groundtruth(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Parse a TUM trajectory: (timestamps float64 [N] s, world_from_camera float64 [N, 4, 4]).

    Every pose is checked: finite, unit-norm quaternion (to 1e-2, then normalised), rigid.
    """
    timestamps, poses = [], []
    for line_number, line in enumerate(read_dataset_text(path).splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        try:
            values = np.array([float(v) for v in line.replace(",", " ").split()])
        except ValueError:
            raise DatasetError(path, f"line {line_number}: not numbers") from None
        if values.shape != (8,):
            raise DatasetError(path, f"line {line_number}: expected 'timestamp tx ty tz qx qy qz qw' (8 numbers), got {values.size}")
        if not np.all(np.isfinite(values)):
            raise DatasetError(path, f"line {line_number}: pose has non-finite entries")
        norm = np.linalg.norm(values[4:])
        if abs(norm - 1.0) > 1e-2:
            raise DatasetError(path, f"line {line_number}: quaternion norm is {norm:.4f}, not 1 (not a rotation)")
        pose = transform_from_translation_quat(values[1:4], values[4:])
        poses.append(check_rigid(pose, path, f"line {line_number}"))
        timestamps.append(values[0])
    if len(timestamps) > 1 and np.any(np.diff(timestamps) <= 0):
        raise DatasetError(path, "timestamps are not strictly increasing")
    return np.array(timestamps, dtype=np.float64), np.array(poses, dtype=np.float64).reshape(-1, 4, 4)


def associate(color_times: np.ndarray, depth_times: np.ndarray, max_difference_s: float) -> list[tuple[int, int]]:
    """Pair color and depth timestamps one to one, closest pairs first, within max_difference_s.

    The greedy matching of TUM's own associate.py: every (color, depth) pair within the threshold is a
    candidate; candidates are taken in order of increasing time gap, each image at most once. So two
    color frames never share a depth image (a plain nearest-neighbour match can do that).

    Args:
        color_times: float64 [Nc] seconds, increasing.
        depth_times: float64 [Nd] seconds, increasing.
        max_difference_s: Largest accepted gap in seconds.

    Returns:
        (color index, depth index) pairs in color order.
    """
    if len(depth_times) == 0 or len(color_times) == 0:
        return []
    lo = np.searchsorted(depth_times, color_times - max_difference_s, side="left")
    hi = np.searchsorted(depth_times, color_times + max_difference_s, side="right")
    counts = hi - lo
    colors = np.repeat(np.arange(len(color_times)), counts)
    depths = np.concatenate([np.arange(a, b) for a, b in zip(lo, hi)]) if counts.sum() else np.zeros(0, int)
    gaps = np.abs(depth_times[depths] - color_times[colors])
    keep = gaps <= max_difference_s
    colors, depths, gaps = colors[keep], depths[keep], gaps[keep]
    used_colors, used_depths, pairs = set(), set(), []
    for k in np.lexsort((depths, colors, gaps)):  # by gap, ties by color then depth: deterministic
        c, d = int(colors[k]), int(depths[k])
        if c not in used_colors and d not in used_depths:
            used_colors.add(c)
            used_depths.add(d)
            pairs.append((c, d))
    return sorted(pairs)


def interpolate_pose(times: np.ndarray, poses: np.ndarray, t: float, max_gap_s: float = MAX_POSE_GAP_S) -> np.ndarray | None:
    """world_from_camera at time t between the bracketing samples, or None outside/over a gap.

    Args:
        times: float64 [N] sample times in seconds, increasing.
        poses: float64 [N, 4, 4] world_from_camera samples.
        t: Query time in seconds.
        max_gap_s: Largest bracketing interval that is interpolated.
    """
    if len(times) == 0 or t < times[0] or t > times[-1]:
        return None
    right = int(np.searchsorted(times, t))
    if times[right] == t:
        return poses[right].copy()
    left = right - 1
    if times[right] - times[left] > max_gap_s + 1e-9:  # timestamps carry ~1e-6 s of decimal rounding
        return None
    fraction = (t - times[left]) / (times[right] - times[left])
    q = slerp_xyzw(quat_xyzw_from_rotation(poses[left, :3, :3]), quat_xyzw_from_rotation(poses[right, :3, :3]), fraction)
    translation = (1 - fraction) * poses[left, :3, 3] + fraction * poses[right, :3, 3]
    return transform_from_translation_quat(translation, q)


class TumDataset(FrameFilesDataset):
    """A TUM RGB-D sequence; see the module docstring for the files and the association."""

    layout = "tum"

    def __init__(self, root: str | Path, config: DatasetConfig | None = None) -> None:
        root = Path(root)
        config = config or DatasetConfig()
        color_times, color_names = read_tum_list(require_file(root / "rgb.txt", "'timestamp rgb/file.png' lines"))
        depth_times, depth_names = read_tum_list(require_file(root / "depth.txt", "'timestamp depth/file.png' lines"))
        for times, path in ((color_times, root / "rgb.txt"), (depth_times, root / "depth.txt")):
            if len(times) > 1 and np.any(np.diff(times) < 0):
                raise DatasetError(path, "timestamps are not increasing")
        pairs = associate(color_times, depth_times, config.max_time_difference_s)
        if not pairs:
            raise DatasetError(root, f"empty sequence: no color/depth pair within {config.max_time_difference_s} s")
        self._timestamps = [float(color_times[c]) for c, _ in pairs]
        self._color_files = [root / color_names[c] for c, _ in pairs]
        self._depth_files = [root / depth_names[d] for _, d in pairs]
        for path in self._color_files + self._depth_files:
            if not path.is_file():
                raise DatasetFileNotFoundError(path, "image listed in rgb.txt/depth.txt not found")
        self._poses = self._frame_poses(root / "groundtruth.txt")
        super().__init__(
            root, config, native_K=self._intrinsics(root, config), native_size=TUM_SIZE, depth_scale=TUM_DEPTH_SCALE,
            has_poses=(root / "groundtruth.txt").is_file(), has_semantics=False,
        )

    def _frame_poses(self, path: Path) -> list[np.ndarray | None]:
        if not path.is_file():
            return [None] * len(self._timestamps)
        times, poses = read_tum_groundtruth(path)
        return [interpolate_pose(times, poses, t) for t in self._timestamps]

    @staticmethod
    def _intrinsics(root: Path, config: DatasetConfig) -> np.ndarray:
        camera = camera_name_from_path(root)
        if camera is None:
            if None in (config.fx, config.fy, config.cx, config.cy):
                raise DatasetError(
                    root, "cannot tell the Freiburg camera (fr1/fr2/fr3) from the folder name; rename it or set fx, fy, cx, cy"
                )
            fx, fy, cx, cy = config.fx, config.fy, config.cx, config.cy
        else:
            fx, fy, cx, cy = TUM_INTRINSICS[camera]
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
