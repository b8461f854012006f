"""Colour registered to depth, for sensors whose colour camera is not their depth camera.

A Kinect v1 (and datasets recorded raw from one, such as Microsoft's 7-Scenes) has two cameras: the depth
image is the infrared camera's, the colour image another camera's, a few centimetres away with its own
focal length (on 7-Scenes about 10 % shorter: colour sees a wider field). Used as if they were one camera,
each colour pixel lands on the wrong surface, by up to 20 pixels at 640 x 480, so the map's colours and the
photometric tracking term disagree with the depth. The SLAM works in the depth camera's frame; this module
samples, for every depth pixel, the colour pixel that sees the same point:

    X = depth * K_depth^-1 [u, v, 1],   x_colour = K_colour (R X + t)

(R, t: colour_from_depth). Pixels without a depth sample at the frame's median depth, where the
translation's parallax is the typical one. Colour pixels hidden from the depth camera are never looked at;
depth pixels hidden from the colour camera (behind a nearer object in its view) get that object's colour:
there is no occlusion test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from neds_slam.common.value_range import FOCAL_PX, out_of_range
from neds_slam.datasets.errors import DatasetError

#: How far from orthonormal (largest |R^T R - I| entry) a given rotation may be: a calibration's printed
#: digits, not a typo.
ROTATION_TOLERANCE = 1e-3


@dataclass(frozen=True)
class ColorCameraConfig:
    """The colour camera of a sensor whose colour and depth cameras differ (`dataset.color_camera`, or the
    `color:` block of an own-camera `camera.yaml`).

    Attributes:
        fx: Focal length along x in pixels at the colour images' native size; `fy` along y.
        cx: Principal point x in pixels (pixel centres at integers); `cy` along y.
        width: Native colour image width in pixels; None: the depth images' width. `height` likewise.
        translation_m: t of colour_from_depth in metres: a point X in the depth camera's frame is at
            R X + t in the colour camera's (OpenCV axes: x right, y down, z forward).
        rotation: R of colour_from_depth, 9 numbers row by row; None: identity.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int | None = None
    height: int | None = None
    translation_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple[float, float, float, float, float, float, float, float, float] | None = None

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise DatasetError(None, f"dataset.color_camera.{name}: expected a finite number, got {value!r}")
        for name in ("fx", "fy"):
            if not getattr(self, name) > 0:
                raise DatasetError(None, f"dataset.color_camera.{name}: must be positive, got {getattr(self, name)}")
            problem = out_of_range(f"dataset.color_camera.{name}", getattr(self, name), FOCAL_PX)
            if problem:
                raise DatasetError(None, problem)
        for name in ("width", "height"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
                raise DatasetError(None, f"dataset.color_camera.{name}: must be a positive integer, got {value!r}")
        if len(self.translation_m) != 3 or not all(math.isfinite(float(v)) for v in self.translation_m):
            raise DatasetError(None, f"dataset.color_camera.translation_m: expected 3 finite numbers, got {self.translation_m!r}")
        if self.rotation is not None:
            if len(self.rotation) != 9:
                raise DatasetError(None, f"dataset.color_camera.rotation: expected 9 numbers (3 x 3, row by row), "
                                         f"got {len(self.rotation)}")
            R = self.rotation_matrix
            error = float(np.abs(R.T @ R - np.eye(3)).max())
            if not error <= ROTATION_TOLERANCE or not np.linalg.det(R) > 0:
                raise DatasetError(None, f"dataset.color_camera.rotation: not a rotation (|R^T R - I| up to {error:.2g}, "
                                         f"det {np.linalg.det(R):.3g})")

    @property
    def K(self) -> np.ndarray:
        """float64 [3, 3] intrinsics of the colour camera at its native size."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def rotation_matrix(self) -> np.ndarray:
        """float64 [3, 3] R of colour_from_depth."""
        return np.eye(3) if self.rotation is None else np.asarray(self.rotation, dtype=np.float64).reshape(3, 3)

    def size(self, depth_size: tuple[int, int]) -> tuple[int, int]:
        """(width, height) of the native colour images, given the depth images' (width, height)."""
        return (self.width or depth_size[0], self.height or depth_size[1])


def color_pixels_for_depth(depth_m: np.ndarray, K_depth: np.ndarray,
                           camera: ColorCameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """Where each depth pixel's point appears in the colour image.

    Args:
        depth_m: float [H, W] depth in metres at the depth camera's native size, 0 where invalid.
        K_depth: [3, 3] intrinsics of the depth camera at that size.
        camera: the colour camera.

    Returns:
        (u, v): float32 [H, W] each, colour pixel coordinates (pixel centres at integers); pixels without a
        depth use the frame's median depth (1 m when no pixel has one).
    """
    height, width = depth_m.shape
    valid = depth_m > 0
    fill = float(np.median(depth_m[valid])) if valid.any() else 1.0
    z = np.where(valid, depth_m, fill).astype(np.float64)
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    x = (u - K_depth[0, 2]) / K_depth[0, 0] * z
    y = (v - K_depth[1, 2]) / K_depth[1, 1] * z
    points = np.stack([x, y, z], axis=-1) @ camera.rotation_matrix.T + np.asarray(camera.translation_m, dtype=np.float64)
    # A point behind the colour camera has no colour pixel: it samples the image's edge (see the sampling).
    zc = np.maximum(points[..., 2], 1e-6)
    u_color = camera.fx * points[..., 0] / zc + camera.cx
    v_color = camera.fy * points[..., 1] / zc + camera.cy
    return u_color.astype(np.float32), v_color.astype(np.float32)


def sample_bilinear(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """image [Hc, Wc, C] sampled at the float pixel coordinates u, v [H, W] (centres at integers),
    clamped to the image's edge pixels outside it: [H, W, C] of image's dtype (float)."""
    height, width = image.shape[:2]
    u = np.clip(u, 0.0, width - 1.0)
    v = np.clip(v, 0.0, height - 1.0)
    u0 = np.minimum(np.floor(u).astype(np.int64), width - 2 if width > 1 else 0)
    v0 = np.minimum(np.floor(v).astype(np.int64), height - 2 if height > 1 else 0)
    u1 = np.minimum(u0 + 1, width - 1)
    v1 = np.minimum(v0 + 1, height - 1)
    fu = (u - u0)[..., None].astype(image.dtype)
    fv = (v - v0)[..., None].astype(image.dtype)
    top = image[v0, u0] * (1 - fu) + image[v0, u1] * fu
    bottom = image[v1, u0] * (1 - fu) + image[v1, u1] * fu
    return top * (1 - fv) + bottom * fv


def sample_nearest(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """image [Hc, Wc] (class ids) at the pixels nearest u, v [H, W], clamped to the image: [H, W]."""
    height, width = image.shape[:2]
    columns = np.clip(np.rint(u).astype(np.int64), 0, width - 1)
    rows = np.clip(np.rint(v).astype(np.int64), 0, height - 1)
    return image[rows, columns]


def register_color_to_depth(color: np.ndarray, labels: np.ndarray | None, depth_m: np.ndarray, K_depth: np.ndarray,
                            camera: ColorCameraConfig) -> tuple[np.ndarray, np.ndarray | None]:
    """The colour (bilinear) and the labels of the colour image (nearest, no class mixing) seen from the
    depth camera: the images a single RGB-D camera at the depth camera's place would have given.

    Args:
        color: float32 [Hc, Wc, 3] RGB in [0, 1] at the colour camera's native size.
        labels: int [Hc, Wc] class ids of the colour image, or None.
        depth_m: float [H, W] depth in metres at the depth camera's native size, 0 where invalid.
        K_depth: [3, 3] depth intrinsics at that size.
        camera: the colour camera.

    Returns:
        (color float32 [H, W, 3], labels [H, W] or None).
    """
    u, v = color_pixels_for_depth(depth_m, K_depth, camera)
    registered = sample_bilinear(color.astype(np.float32, copy=False), u, v).astype(np.float32)
    return registered, None if labels is None else sample_nearest(labels, u, v)
