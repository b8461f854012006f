"""Allowed ranges of numeric values: config keys (neds_slam/configs/ranges.py), command-line options
(neds_slam/commands/options.py) and the synthetic scene's arguments share one `Range` and one message,
`<name>: <value> is out of range; allowed: [low, high)`. NaN and infinity are in no range."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Range:
    """An interval of allowed values; None is unbounded, `open_low` / `open_high` exclude the bound."""

    low: float | None = None
    high: float | None = None
    open_low: bool = False
    open_high: bool = False

    def __contains__(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if self.low is not None and (value < self.low or (self.open_low and value == self.low)):
            return False
        return not (self.high is not None and (value > self.high or (self.open_high and value == self.high)))

    def __str__(self) -> str:
        low = "-inf" if self.low is None else _number(self.low)
        high = "inf" if self.high is None else _number(self.high)
        left = "(" if self.open_low or self.low is None else "["
        right = ")" if self.open_high or self.high is None else "]"
        return f"{left}{low}, {high}{right}"


def _number(value: float) -> str:
    """An integer bound in full (a seed's 9223372036854775807, not 9.22337e+18), others as %g."""
    return str(int(value)) if float(value).is_integer() else f"{value:g}"


COUNT = Range(0)  # iterations, sizes that may be 0 (off)
AT_LEAST_ONE = Range(1)
POSITIVE = Range(0, open_low=True)
NON_NEGATIVE = Range(0)
UNIT = Range(0, 1)
UNIT_POSITIVE = Range(0, 1, open_low=True)
SEED = Range(0, 2**63 - 1)
#: Image sides a command makes (render, synth): a 100000 px side would be a memory error, not an image.
IMAGE_SIDE = Range(1, 16384)
#: Pixels of one image a command makes (render, synth): each side may reach IMAGE_SIDE, but not both at once
#: (16384 x 16384 took 10 GB for one synthetic frame and was killed for memory): 8192 x 8192, beyond 8K video.
MAX_IMAGE_PIXELS = 8192 * 8192


def image_pixels_problem(names: str, width: int, height: int) -> str | None:
    """The message for a `width` x `height` image over MAX_IMAGE_PIXELS (None when it fits); `names` names the
    two options or keys, e.g. "--width x --height"."""
    if width * height <= MAX_IMAGE_PIXELS:
        return None
    return (f"{names}: {width} x {height} = {width * height} pixels is out of range; allowed: at most "
            f"{MAX_IMAGE_PIXELS} (8192 x 8192)")


#: Worker processes of a sweep or ablation: each its own torch and Warp; 1024 is beyond any one host.
WORKERS = Range(1, 1024)
#: Focal lengths in pixels (camera.yaml, dataset.fx / fy, a colour camera's): a 16384 px telephoto image is
#: about 1e5; 1e30 is a typo.
FOCAL_PX = Range(0, 1e6, open_low=True)
#: Depth units per metre (camera.yaml's and dataset.depth_scale): 1000 for millimetres, 5000 for TUM.
DEPTH_SCALE = Range(0, 1e6, open_low=True)


def out_of_range(name: str, value: float, allowed: Range) -> str | None:
    """The message for `value` outside `allowed` (None when it is inside)."""
    return None if value in allowed else f"{name}: {value!r} is out of range; allowed: {allowed}"
