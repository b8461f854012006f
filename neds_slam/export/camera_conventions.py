"""Camera conventions: our OpenCV camera axes against USD's, and pinhole intrinsics as USD lens attributes.

Our cameras (docs/conventions.md) use OpenCV axes: +x right, +y down, +z forward (the viewing direction).
A `UsdGeom.Camera` looks down its local -z with +y up and +x right. The two frames share the x axis and
differ by a half turn about it, so `opencv_camera_from_usd_camera = diag(1, -1, -1, 1)`; this module is
the one place that conversion is written.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from neds_slam.common.errors import brief
from neds_slam.common.value_range import FOCAL_PX, IMAGE_SIDE, out_of_range
from neds_slam.export.errors import ExportError
from neds_slam.common.text_files import read_text
from neds_slam.common.text_files import parse_json

# p_opencv_camera = OPENCV_CAMERA_FROM_USD_CAMERA @ p_usd_camera (it is its own inverse).
OPENCV_CAMERA_FROM_USD_CAMERA = np.diag([1.0, -1.0, -1.0, 1.0])

# Width of the virtual film back the intrinsics are expressed on, in USD lens units (see usd_lens).
DEFAULT_HORIZONTAL_APERTURE = 36.0


def world_from_usd_camera(world_from_camera: np.ndarray) -> np.ndarray:
    """Convert camera poses from OpenCV camera axes to USD camera axes.

    Args:
        world_from_camera: [..., 4, 4] poses (column vectors) whose camera frame has OpenCV axes
            (x right, y down, z forward).

    Returns:
        [..., 4, 4] `world_from_usd_camera`: the same cameras with USD axes (x right, y up, looking down -z),
        so that a point with z > 0 in the OpenCV camera has z < 0 in the USD camera, and the same pixel.
    """
    world_from_camera = np.asarray(world_from_camera, dtype=np.float64)
    if world_from_camera.shape[-2:] != (4, 4):
        raise ValueError(f"world_from_camera: expected shape [..., 4, 4], got {list(world_from_camera.shape)}")
    return world_from_camera @ OPENCV_CAMERA_FROM_USD_CAMERA


@dataclass(frozen=True)
class CameraIntrinsics:
    """A pinhole camera in pixels; pixel (u, v) is centred at (u, v), so cx = (width - 1) / 2 is centred."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:
        """[3, 3] float64 intrinsics matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def resized(self, width: int, height: int) -> "CameraIntrinsics":
        """The same field of view at another image size (pixel-centre convention kept)."""
        sx, sy = width / self.width, height / self.height
        return CameraIntrinsics(int(width), int(height), self.fx * sx, self.fy * sy,
                                (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5)

    @classmethod
    def from_fov(cls, width: int, height: int, horizontal_fov_deg: float = 60.0) -> "CameraIntrinsics":
        """A centred camera with square pixels and the given horizontal field of view."""
        f = 0.5 * width / np.tan(np.radians(horizontal_fov_deg) / 2)
        return cls(int(width), int(height), float(f), float(f), (width - 1) / 2, (height - 1) / 2)

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> "CameraIntrinsics":
        """Read a run folder's `intrinsics.json` = {"width", "height", "fx", "fy", "cx", "cy"}."""
        try:
            data = parse_json(read_text(path))
        except (OSError, ValueError) as error:  # JSONDecodeError and TextFileError are ValueErrors
            raise ExportError(f"{path}: cannot read intrinsics: {getattr(error, 'problem', error)}") from None
        keys = ("width", "height", "fx", "fy", "cx", "cy")
        missing = [k for k in keys if not isinstance(data, dict) or k not in data]
        if missing:
            raise ExportError(f"{path}: intrinsics lack {', '.join(missing)}")
        values = [data[k] for k in keys]
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values):
            raise ExportError(f"{path}: intrinsics must be finite numbers, got {brief(dict(zip(keys, values)))}")
        intrinsics = cls(int(data["width"]), int(data["height"]), float(data["fx"]), float(data["fy"]),
                         float(data["cx"]), float(data["cy"]))
        if intrinsics.width <= 0 or intrinsics.height <= 0 or not (intrinsics.fx > 0 and intrinsics.fy > 0):
            raise ExportError(f"{path}: intrinsics need positive width, height, fx, fy; got {intrinsics}")
        # The ranges a run's camera has (a 10^6 px side was the renderer's int32 traceback in render).
        for key, allowed in (("width", IMAGE_SIDE), ("height", IMAGE_SIDE), ("fx", FOCAL_PX), ("fy", FOCAL_PX)):
            problem = out_of_range(key, data[key], allowed)
            if problem:
                raise ExportError(f"{path}: {problem}")
        return intrinsics


def usd_lens(intrinsics: CameraIntrinsics, *, horizontal_aperture: float = DEFAULT_HORIZONTAL_APERTURE) -> dict:
    """The `UsdGeom.Camera` lens attributes that reproduce a pinhole camera's projection.

    USD states focal length and apertures in tenths of a scene unit; only their ratios enter the projection.
    We put the image on a virtual film back `horizontal_aperture` units wide (36 by default, a full-frame
    "35 mm" back), i.e. one pixel is `horizontal_aperture / width` units, and express the focal length and
    the principal-point offset on the same scale. With fy != fx the vertical pixel pitch is scaled so that
    the vertical field of view is kept. The aperture offsets move the window centre to (cx, cy): USD's +y is
    our -v, hence the sign difference between the two offsets.

    Returns:
        {"focalLength", "horizontalAperture", "verticalAperture", "horizontalApertureOffset",
        "verticalApertureOffset"} as floats.
    """
    pitch_x = horizontal_aperture / intrinsics.width
    pitch_y = pitch_x * intrinsics.fx / intrinsics.fy
    return {
        "focalLength": intrinsics.fx * pitch_x,
        "horizontalAperture": horizontal_aperture,
        "verticalAperture": intrinsics.height * pitch_y,
        "horizontalApertureOffset": ((intrinsics.width - 1) / 2 - intrinsics.cx) * pitch_x,
        "verticalApertureOffset": (intrinsics.cy - (intrinsics.height - 1) / 2) * pitch_y,
    }
