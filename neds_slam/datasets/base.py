"""The frame type every loader returns, the lazy dataset base class they share, and the base of the layouts
that keep one file per image per frame.

A loader subclass only says where its files are: how many frames the full sequence has, each frame's
timestamp and pose (parsed when the dataset is opened, which is the cheap check of the pose files), and how
to read one frame's images. This class applies the frame range and stride, the intrinsics and depth-scale
overrides, the downscale, and the per-frame size checks, identically for every layout.
"""

from __future__ import annotations

import abc
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from neds_slam.datasets.camera import principal_point_problem
from neds_slam.datasets.config import DatasetConfig
from neds_slam.datasets.errors import DatasetError
from neds_slam.datasets.image_io import read_color, read_depth_raw, read_labels, resize_area, resize_nearest, scale_intrinsics
from neds_slam.datasets.registration import ColorCameraConfig, register_color_to_depth

#: The largest 16-bit depth value. Kinect-based datasets (7-Scenes, whose redkitchen frames 836-880 hold
#: thousands of them) store "no measurement" as 65535 as well as 0, and in any depth scale it is the
#: saturated maximum (65.5 m at 1000 units per metre, 10 m at Replica's 6553.5), never a measurement:
#: kept, it became Gaussians tens of metres away and ground-truth depth that no render can match.
SATURATED_DEPTH_RAW = 65535


@dataclass(frozen=True)
class Frame:
    """One RGB-D frame.

    Attributes:
        index: Index of the frame in the full sequence (before range and stride are applied).
        timestamp: Capture time in seconds (the layout's clock, or index / 30 where it has none).
        color: float32 [H, W, 3] RGB in [0, 1].
        depth: float32 [H, W] camera-z depth in metres; 0 = invalid.
        semantics: int64 [H, W] class ids (0 = unlabeled), or None when the layout has no labels.
        K: float64 [3, 3] pinhole intrinsics of these images, pixel (u, v) centred at (u, v).
        world_from_camera: float64 [4, 4] ground-truth pose (OpenCV camera axes: x right, y down,
            z forward), or None when there is none for this frame.
        pose_valid: True when world_from_camera is a usable ground-truth pose.
    """

    index: int
    timestamp: float
    color: np.ndarray
    depth: np.ndarray
    semantics: np.ndarray | None
    K: np.ndarray
    world_from_camera: np.ndarray | None
    pose_valid: bool

    @property
    def height(self) -> int:
        """Image height in pixels."""
        return int(self.depth.shape[0])

    @property
    def width(self) -> int:
        """Image width in pixels."""
        return int(self.depth.shape[1])


@dataclass(frozen=True)
class FrameImages:
    """What a loader reads for one frame, at the native resolution, before the shared processing.

    Attributes:
        color: float32 [H, W, 3] RGB in [0, 1].
        depth_raw: uint16 [H, W] stored depth units (0 = invalid).
        semantics: int64 [H, W] class ids, or None.
        color_path: File the color came from (for error messages); likewise depth_path, semantics_path.
    """

    color: np.ndarray
    depth_raw: np.ndarray
    semantics: np.ndarray | None
    color_path: Path
    depth_path: Path
    semantics_path: Path | None = None


class RGBDDataset(abc.ABC):
    """A lazy RGB-D sequence: `len(ds)`, `ds[i] -> Frame` (read on access), after range and stride.

    Attributes:
        root: The dataset folder.
        name: Short name of the sequence (its folder name).
        layout: Which loader read it ("replica", "tum", "scannet", "own", "synthetic").
        config: The DatasetConfig it was opened with.
        depth_scale: Stored depth units per metre in use (after override).
        has_poses: Whether the layout provides ground-truth poses (single frames may still lack one).
        has_semantics: Whether frames carry semantic label images.
        num_classes: Number of class ids (max id + 1) when the layout states it, else None.
        color_camera: The colour camera colour is registered from (`dataset.color_camera`, else the
            layout's, e.g. an own camera.yaml's `color:` block), or None; `color_camera_source` says which.
    """

    layout: str = "rgbd"

    def __init__(
        self,
        root: Path,
        config: DatasetConfig,
        *,
        native_K: np.ndarray,
        native_size: tuple[int, int],
        depth_scale: float,
        has_poses: bool,
        has_semantics: bool,
        num_classes: int | None = None,
        color_camera: ColorCameraConfig | None = None,
    ) -> None:
        self.root = Path(root)
        self.name = self.root.resolve().name
        self.config = config
        self.depth_scale = float(config.depth_scale if config.depth_scale is not None else depth_scale)
        self.has_poses = has_poses
        self.has_semantics = has_semantics
        self.num_classes = num_classes
        self._native_size = native_size
        # The run's dataset.color_camera wins over the layout's (an own camera.yaml's `color:` block).
        self.color_camera = config.color_camera if config.color_camera is not None else color_camera
        self.color_camera_source = ("dataset.color_camera" if config.color_camera is not None
                                    else f"{self.root / 'camera.yaml'}'s color: block" if color_camera is not None else None)
        self._native_K = self._override_intrinsics(np.asarray(native_K, dtype=np.float64), config)
        self._check_principal_point(config)
        self._size = (
            max(1, int(round(native_size[0] / config.downscale))),
            max(1, int(round(native_size[1] / config.downscale))),
        )
        self._K = scale_intrinsics(self._native_K, native_size, self._size)
        self._indices = self._select_indices(config)

    # --- what a layout provides -------------------------------------------------------------------

    @abc.abstractmethod
    def _num_source_frames(self) -> int:
        """Number of frames in the full sequence."""

    @abc.abstractmethod
    def _timestamp(self, index: int) -> float:
        """Timestamp in seconds of source frame `index`."""

    @abc.abstractmethod
    def _world_from_camera(self, index: int) -> np.ndarray | None:
        """Ground-truth pose [4, 4] of source frame `index` (OpenCV axes), or None if it has none."""

    @abc.abstractmethod
    def _read_images(self, index: int) -> FrameImages:
        """Read source frame `index`'s images at the native resolution."""

    # --- public interface -------------------------------------------------------------------------

    @property
    def K(self) -> np.ndarray:
        """float64 [3, 3] intrinsics of the returned frames (after override and downscale)."""
        return self._K.copy()

    @property
    def width(self) -> int:
        """Width in pixels of the returned frames."""
        return self._size[0]

    @property
    def height(self) -> int:
        """Height in pixels of the returned frames."""
        return self._size[1]

    @property
    def source_indices(self) -> list[int]:
        """Index in the full sequence of each frame of this dataset."""
        return list(self._indices)

    def __len__(self) -> int:
        return len(self._indices)

    def __iter__(self) -> Iterator[Frame]:
        for i in range(len(self)):
            yield self[i]

    def __getitem__(self, i: int) -> Frame:
        if not -len(self) <= i < len(self):
            raise IndexError(f"frame {i} out of range for a dataset of {len(self)} frames")
        index = self._indices[i]
        images = self._read_images(index)
        self._check_sizes(images)
        pose = self._world_from_camera(index)
        depth = self._native_depth_metres(images.depth_raw)
        color, semantics = images.color, images.semantics
        if self.color_camera is not None:
            color, semantics = register_color_to_depth(color, semantics, depth, self._native_K, self.color_camera)
        return Frame(
            index=index,
            timestamp=float(self._timestamp(index)),
            color=resize_area(color, *self._size),
            depth=resize_nearest(depth, *self._size),
            semantics=None if semantics is None else resize_nearest(semantics, *self._size),
            K=self.K,
            world_from_camera=None if pose is None else pose.copy(),
            pose_valid=pose is not None,
        )

    def check_size_for_slam(self, minimum: int) -> None:
        """Raise a DatasetError when the output images are smaller than `minimum` pixels on a side (a run's
        SSIM needs its 11 x 11 window), naming `dataset.downscale` when it is the cause."""
        if min(self._size) >= minimum:
            return
        native = f"{self._native_size[0]}x{self._native_size[1]}"
        cause = (f"dataset.downscale: {self.config.downscale:g} makes the {native} frames of {self.root}"
                 if self.config.downscale > 1 else f"{self.root}: the frames are")
        hint = "; lower it (--downscale 1 keeps the frames as they are)" if self.config.downscale > 1 else ""
        raise DatasetError(None, f"{cause} {self._size[0]}x{self._size[1]}; SLAM needs at least {minimum} px on "
                                 f"each side{hint}")

    def check_frames(self, *, label_count: int | None = None) -> list[int]:
        """Read every frame's files once, as a run will (decode, channels, bit depth, sizes), so that a bad
        file stops the run before its first frame rather than an hour into it.

        Args:
            label_count: when given, every label image's ids must lie below it (the run's class count).

        Returns:
            The positions (0-based, in this dataset) of frames without a single valid depth pixel.

        Raises:
            DatasetError: naming the first bad file.
        """
        no_depth = []
        for position, index in enumerate(self._indices):
            images = self._read_images(index)
            self._check_sizes(images)
            if label_count is not None and images.semantics is not None and images.semantics.size:
                largest = int(images.semantics.max())
                if largest >= label_count:
                    raise DatasetError(images.semantics_path or self.root,
                                       f"class id {largest} is not below the class count {label_count} "
                                       "(set semantics.num_classes or fix classes.json)")
            if not (self._depth_metres(images.depth_raw) > 0).any():
                no_depth.append(position)
        return no_depth

    def timestamps(self) -> np.ndarray:
        """float64 [N] timestamps in seconds of this dataset's frames, without reading images."""
        return np.array([self._timestamp(i) for i in self._indices], dtype=np.float64)

    def gt_world_from_camera(self) -> np.ndarray:
        """float64 [N, 4, 4] ground-truth poses of this dataset's frames (NaN where a frame has none)."""
        out = np.full((len(self), 4, 4), np.nan)
        for k, index in enumerate(self._indices):
            pose = self._world_from_camera(index)
            if pose is not None:
                out[k] = pose
        return out

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.root)!r}, frames={len(self)}, size={self.width}x{self.height})"

    # --- shared processing ------------------------------------------------------------------------

    @staticmethod
    def _override_intrinsics(K: np.ndarray, config: DatasetConfig) -> np.ndarray:
        K = K.copy()
        for value, (row, col) in ((config.fx, (0, 0)), (config.fy, (1, 1)), (config.cx, (0, 2)), (config.cy, (1, 2))):
            if value is not None:
                K[row, col] = value
        return K

    def _check_principal_point(self, config: DatasetConfig) -> None:
        """The principal point on the image, naming the config key that set it (or the folder: a layout's
        own file, such as camera.yaml, is checked where it is read)."""
        for key, (row, axis), side in (("cx", (0, 0), "width"), ("cy", (1, 1), "height")):
            problem = principal_point_problem(float(self._native_K[row, 2]), self._native_size[axis], side)
            if problem:
                given = getattr(config, key) is not None
                raise DatasetError(None if given else self.root, f"{'dataset.' if given else ''}{key}: {problem}")

    def _select_indices(self, config: DatasetConfig) -> list[int]:
        total = self._num_source_frames()
        if total == 0:
            raise DatasetError(self.root, "empty sequence: no frames found")
        stop = total if config.stop is None else min(config.stop, total)
        indices = list(range(config.start, stop, config.stride))
        if not indices:
            raise DatasetError(self.root, f"frame range start={config.start} stop={config.stop} selects none of {total} frames")
        return indices

    def _check_sizes(self, images: FrameImages) -> None:
        width, height = self._native_size
        # With a separate colour camera, colour (and the labels, which label colour pixels) has its own size.
        color_width, color_height = self._native_size if self.color_camera is None else self.color_camera.size(self._native_size)
        of_camera = "" if self.color_camera is None else f" (by {self.color_camera_source})"
        if images.color.shape[:2] != (color_height, color_width):
            raise DatasetError(images.color_path, f"color is {images.color.shape[1]}x{images.color.shape[0]}, "
                                                  f"expected {color_width}x{color_height}{of_camera}")
        if images.depth_raw.shape != (height, width):
            raise DatasetError(
                images.depth_path,
                f"depth is {images.depth_raw.shape[1]}x{images.depth_raw.shape[0]} but "
                + (f"color is {width}x{height}" if self.color_camera is None else f"the depth camera's is {width}x{height}"),
            )
        if images.semantics is not None and images.semantics.shape != (color_height, color_width):
            raise DatasetError(
                images.semantics_path,
                f"semantic labels are {images.semantics.shape[1]}x{images.semantics.shape[0]}, "
                f"expected {color_width}x{color_height}{of_camera}",
            )

    def _native_depth_metres(self, depth_raw: np.ndarray) -> np.ndarray:
        """float32 metres at the native size; 0 (invalid) where the raw depth is 0 or SATURATED_DEPTH_RAW,
        or beyond `max_depth_m`."""
        depth_raw = np.where(depth_raw == SATURATED_DEPTH_RAW, 0, depth_raw)
        depth = depth_raw.astype(np.float32) / np.float32(self.depth_scale)
        if self.config.max_depth_m is not None:
            depth[depth > self.config.max_depth_m] = 0.0
        return depth

    def _depth_metres(self, depth_raw: np.ndarray) -> np.ndarray:
        """Metres at the output size (see `_native_depth_metres`)."""
        return resize_nearest(self._native_depth_metres(depth_raw), *self._size)


class FrameFilesDataset(RGBDDataset):
    """A layout that keeps, per frame, a colour file, a 16-bit depth file, optionally a label file, a
    timestamp and optionally a ground-truth pose (Replica, ScanNet, TUM, a user's own recordings).

    A subclass fills the lists, one entry per source frame, before calling `RGBDDataset.__init__`:
    `_color_files`, `_depth_files`, `_label_files` (or None without labels), `_timestamps` (seconds) and
    `_poses` (world_from_camera float64 [4, 4], or None where a frame has none). It overrides
    `_read_images` only where its files need more than reading (ScanNet resizes its colour and labels).
    """

    _color_files: list[Path]
    _depth_files: list[Path]
    _label_files: list[Path] | None = None
    _timestamps: list[float]
    _poses: list[np.ndarray | None]

    def _num_source_frames(self) -> int:
        return len(self._color_files)

    def _timestamp(self, index: int) -> float:
        return self._timestamps[index]

    def _world_from_camera(self, index: int) -> np.ndarray | None:
        return self._poses[index]

    def _read_images(self, index: int) -> FrameImages:
        label_path = None if self._label_files is None else self._label_files[index]
        return FrameImages(
            color=read_color(self._color_files[index]),
            depth_raw=read_depth_raw(self._depth_files[index]),
            semantics=None if label_path is None else read_labels(label_path),
            color_path=self._color_files[index],
            depth_path=self._depth_files[index],
            semantics_path=label_path,
        )
