"""The `camera.yaml` intrinsics file of the own-camera and synthetic layouts."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml

from neds_slam.datasets.errors import DatasetError, DatasetFileNotFoundError
from neds_slam.datasets.files import read_dataset_text
from neds_slam.datasets.registration import ColorCameraConfig
from neds_slam.common.errors import yaml_error_text
from neds_slam.common.safe_yaml import load_yaml

CAMERA_KEYS = ("fx", "fy", "cx", "cy", "width", "height", "depth_scale")
#: The keys of camera.yaml's optional `color:` block (a colour camera apart from the depth camera).
COLOR_CAMERA_KEYS = ("fx", "fy", "cx", "cy", "width", "height", "translation_m", "rotation")


@dataclass(frozen=True)
class CameraIntrinsics:
    """A pinhole camera and its depth encoding.

    Attributes:
        fx: Focal length along x in pixels; `fy` along y.
        cx: Principal point x in pixels, pixel centres at integers (cx = (width - 1) / 2 centres it);
            `cy` likewise along y.
        width: Image width in pixels; `height` likewise.
        depth_scale: Stored depth units per metre (depth_m = raw / depth_scale).
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    depth_scale: float

    @property
    def K(self) -> np.ndarray:
        """float64 [3, 3] intrinsics matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def principal_point_problem(value: float, size: int, side: str) -> str | None:
    """What is wrong with a principal point coordinate `value` for an image `size` pixels along `side`
    ("width" or "height"), or None: it must lie on the image, whose pixel centres are 0 .. size - 1 (a
    cx of 5000 for 48 px ran, every pixel's ray bent far off to one side)."""
    if -0.5 <= value <= size - 0.5:
        return None
    return (f"{value:g} lies outside the image ({size} px {side}: -0.5 to {size - 0.5:g}); the principal point "
            "is where the optical axis meets the image")


def _camera_mapping(path: Path) -> dict:
    if not path.is_file():
        raise DatasetFileNotFoundError(path, "camera intrinsics file not found")
    try:
        data = load_yaml(read_dataset_text(path))
    except yaml.YAMLError as error:
        raise DatasetError(path, f"not valid YAML ({yaml_error_text(error)})") from None
    if not isinstance(data, dict):
        raise DatasetError(path, "expected a mapping with keys " + ", ".join(CAMERA_KEYS))
    return data


def read_color_camera(path: str | Path) -> ColorCameraConfig | None:
    """The optional `color:` block of a camera.yaml: the colour camera when it is not the depth camera
    (its fx, fy, cx, cy at the colour images' size; optional width, height, translation_m and rotation of
    colour_from_depth, see `ColorCameraConfig`); None without one."""
    path = Path(path)
    block = _camera_mapping(path).get("color")
    if block is None:
        return None
    if not isinstance(block, dict):
        raise DatasetError(path, f"color: expected a mapping with keys {', '.join(COLOR_CAMERA_KEYS)}, got {block!r}")
    unknown = sorted(set(block) - set(COLOR_CAMERA_KEYS))
    missing = [key for key in ("fx", "fy", "cx", "cy") if key not in block]
    if unknown or missing:
        problem = f"unknown keys {', '.join(unknown)}" if unknown else f"missing keys {', '.join(missing)}"
        raise DatasetError(path, f"color: {problem} (known: {', '.join(COLOR_CAMERA_KEYS)})")
    values = dict(block)
    for key in ("width", "height"):  # 640.0 is 640, as for the depth camera's keys
        if isinstance(values.get(key), float) and values[key].is_integer():
            values[key] = int(values[key])
    for key in ("translation_m", "rotation"):
        if key in values:
            if not isinstance(values[key], list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                            for v in values[key]):
                raise DatasetError(path, f"color.{key}: expected a list of numbers, got {values[key]!r}")
            values[key] = tuple(float(v) for v in values[key])
    try:
        return ColorCameraConfig(**values)
    except DatasetError as error:
        raise DatasetError(path, error.problem.replace("dataset.color_camera.", "color.")) from None


def read_camera_yaml(path: str | Path) -> CameraIntrinsics:
    """Parse and check a camera.yaml with the keys fx, fy, cx, cy, width, height, depth_scale (and an
    optional `color:` block, read by `read_color_camera`)."""
    path = Path(path)
    data = _camera_mapping(path)
    missing = [key for key in CAMERA_KEYS if key not in data]
    if missing:
        raise DatasetError(path, f"missing keys: {', '.join(missing)}")
    values = {}
    for key in CAMERA_KEYS:
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise DatasetError(path, f"{key}: expected a finite number, got {value!r}")
        values[key] = float(value)
    for key in ("fx", "fy", "depth_scale"):
        if values[key] <= 0:
            raise DatasetError(path, f"{key}: must be positive, got {data[key]!r}")
    for key in ("width", "height"):
        if values[key] < 1 or not values[key].is_integer():
            raise DatasetError(path, f"{key}: must be a positive integer, got {data[key]!r}")
    for key, size in (("cx", "width"), ("cy", "height")):
        problem = principal_point_problem(values[key], int(values[size]), size)
        if problem:
            raise DatasetError(path, f"{key}: {problem}")
    return CameraIntrinsics(
        fx=values["fx"], fy=values["fy"], cx=values["cx"], cy=values["cy"],
        width=int(values["width"]), height=int(values["height"]), depth_scale=values["depth_scale"],
    )


def write_camera_yaml(path: str | Path, camera: CameraIntrinsics) -> None:
    """Write `camera` as camera.yaml."""
    Path(path).write_text(yaml.safe_dump(asdict(camera), sort_keys=False))
