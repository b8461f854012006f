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
from neds_slam.common.keys import unknown_key
from neds_slam.common.safe_yaml import load_yaml
from neds_slam.common.value_range import DEPTH_SCALE, FOCAL_PX, IMAGE_SIDE, out_of_range

CAMERA_KEYS = ("fx", "fy", "cx", "cy", "width", "height", "depth_scale")
#: The keys of camera.yaml's optional `color:` block (a colour camera apart from the depth camera).
COLOR_CAMERA_KEYS = ("fx", "fy", "cx", "cy", "width", "height", "translation_m", "rotation")
#: Every top-level key camera.yaml may have; any other is refused (a misspelt `colr:` was dropped).
CAMERA_FILE_KEYS = CAMERA_KEYS + ("color",)
#: The range of each depth camera value (cx, cy: on the image, `principal_point_problem`).
CAMERA_RANGES = {"fx": FOCAL_PX, "fy": FOCAL_PX, "depth_scale": DEPTH_SCALE, "width": IMAGE_SIDE, "height": IMAGE_SIDE}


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
    for key in data:
        if key not in CAMERA_FILE_KEYS:
            raise DatasetError(path, unknown_key(key, CAMERA_FILE_KEYS))
    return data


def read_color_camera(path: str | Path) -> ColorCameraConfig | None:
    """The optional `color:` block of a camera.yaml: the colour camera when it is not the depth camera
    (its fx, fy, cx, cy at the colour images' size; optional width, height, translation_m and rotation of
    colour_from_depth, see `ColorCameraConfig`); None without one."""
    path = Path(path)
    mapping = _camera_mapping(path)
    if "color" not in mapping:
        return None
    block = mapping["color"]
    if block is None:  # `color:` with nothing under it: a block left empty, not "no colour camera"
        raise DatasetError(path, f"color: the block is empty; give its {', '.join(COLOR_CAMERA_KEYS[:4])} "
                                 "(docs/datasets.md) or remove the line")
    if not isinstance(block, dict):
        raise DatasetError(path, f"color: expected a mapping with keys {', '.join(COLOR_CAMERA_KEYS)}, got {block!r}")
    for key in block:
        if key not in COLOR_CAMERA_KEYS:
            raise DatasetError(path, unknown_key(key, COLOR_CAMERA_KEYS, shown=f"color.{key}", known_at=" at color"))
    missing = [key for key in ("fx", "fy", "cx", "cy") if key not in block]
    if missing:
        raise DatasetError(path, f"color: missing keys {', '.join(missing)} (known: {', '.join(COLOR_CAMERA_KEYS)})")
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
    for key in ("width", "height"):
        if not values[key].is_integer():
            raise DatasetError(path, f"{key}: must be a positive integer, got {data[key]!r}")
    for key, allowed in CAMERA_RANGES.items():
        problem = out_of_range(key, data[key], allowed)
        if problem:
            raise DatasetError(path, problem)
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
