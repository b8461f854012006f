"""The dataset section of a run config: which sequence, which frames, and overrides."""

from __future__ import annotations

from dataclasses import dataclass

from neds_slam.common.value_range import DEPTH_SCALE, FOCAL_PX, out_of_range
from neds_slam.datasets.errors import DatasetError
from neds_slam.datasets.registration import ColorCameraConfig

DATASET_TYPES = ("auto", "replica", "tum", "scannet", "own", "synthetic")


@dataclass(frozen=True)
class DatasetConfig:
    """How to open an RGB-D sequence. Plain types only, so it nests in the YAML run config.

    Attributes:
        type: Layout of the folder: "auto" recognises it, or one of "replica", "tum", "scannet", "own",
            "synthetic" forces it.
        start: First frame index (in the full sequence) to use.
        stop: One past the last frame index to use (exclusive); None means the end of the sequence.
        stride: Use every `stride`-th frame of [start, stop).
        downscale: Divide the image width and height by this factor (>= 1); intrinsics follow.
        fx: Focal length override in pixels at the native resolution (before downscale); None keeps the
            layout's value. Likewise `fy`, `cx`, `cy` (principal point, pixel centres at integers).
        depth_scale: Override of the stored depth units per metre (depth_m = raw / depth_scale).
        max_depth_m: Depths beyond this many metres become 0 (invalid); None keeps all.
        max_time_difference_s: TUM only: largest color/depth timestamp gap for an associated pair.
        color_camera: The colour camera when it is not the depth camera (a raw Kinect v1 recording such as
            7-Scenes): colour is then registered to the depth camera's pixels on loading
            (`neds_slam.datasets.registration`); None uses colour as it is, or an own camera.yaml's
            `color:` block.
    """

    type: str = "auto"
    start: int = 0
    stop: int | None = None
    stride: int = 1
    downscale: float = 1.0
    fx: float | None = None
    fy: float | None = None
    cx: float | None = None
    cy: float | None = None
    depth_scale: float | None = None
    max_depth_m: float | None = None
    max_time_difference_s: float = 0.08
    color_camera: ColorCameraConfig | None = None

    def __post_init__(self) -> None:
        if self.type not in DATASET_TYPES:
            raise DatasetError(None, f"dataset.type: {self.type!r} is not one of {DATASET_TYPES}")
        if self.start < 0:
            raise DatasetError(None, f"dataset.start: must be >= 0, got {self.start}")
        if self.stop is not None and self.stop <= self.start:
            raise DatasetError(None, f"dataset.stop: must be greater than dataset.start ({self.start}), got {self.stop}")
        if self.stride < 1:
            raise DatasetError(None, f"dataset.stride: must be >= 1, got {self.stride}")
        if not self.downscale >= 1.0:
            raise DatasetError(None, f"dataset.downscale: must be >= 1, got {self.downscale}")
        for name in ("fx", "fy", "depth_scale", "max_depth_m"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise DatasetError(None, f"dataset.{name}: must be positive, got {value}")
        for name, allowed in (("fx", FOCAL_PX), ("fy", FOCAL_PX), ("depth_scale", DEPTH_SCALE)):
            value = getattr(self, name)
            problem = None if value is None else out_of_range(f"dataset.{name}", value, allowed)
            if problem:
                raise DatasetError(None, problem)
        if not self.max_time_difference_s > 0:
            raise DatasetError(None, f"dataset.max_time_difference_s: must be positive, got {self.max_time_difference_s}")
