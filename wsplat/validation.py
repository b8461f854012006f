"""Checks of the public API's arguments: clear errors naming the argument, before any kernel runs."""

from __future__ import annotations

import math
import numbers

import torch


def check_tensor(name: str, value, shape: tuple, *, dtype: torch.dtype = torch.float32) -> torch.Tensor:
    """Checks that `value` is a tensor of `dtype` whose shape matches `shape` (None = any size).

    Raises:
        ValueError: naming `name`, if the type, dtype or shape is wrong.
    """
    if not isinstance(value, torch.Tensor):
        raise ValueError(f"{name} must be a torch.Tensor, got {type(value).__name__}")
    if value.dtype != dtype:
        raise ValueError(f"{name} must have dtype {dtype}, got {value.dtype}")
    actual = value.shape
    if len(actual) != len(shape) or any(s is not None and s != v for s, v in zip(shape, actual)):
        expected = "[" + ", ".join("*" if s is None else str(s) for s in shape) + "]"  # only when raising
        raise ValueError(f"{name} must have shape {expected}, got {list(actual)}")
    return value


def check_batched(name: str, value, inner: tuple) -> tuple[torch.Tensor, bool]:
    """Accepts `inner` or [C, *inner]; returns the [C, *inner] tensor and whether it was batched."""
    if isinstance(value, torch.Tensor) and value.dim() == len(inner):
        return check_tensor(name, value, inner).unsqueeze(0), False
    return check_tensor(name, value, (None, *inner)), True


def check_same_device(tensors: dict[str, torch.Tensor | None]) -> torch.device:
    """Returns the one device all given tensors live on; raises ValueError naming the odd one."""
    present = {k: v for k, v in tensors.items() if v is not None}
    first_name, first = next(iter(present.items()))
    for name, tensor in present.items():
        if tensor.device != first.device:
            raise ValueError(f"{name} is on {tensor.device} but {first_name} is on {first.device}; all inputs must share one device")
    return first.device


#: How far from orthonormal a camera's rotation block may be (largest |R^T R - I| entry), and its last
#: row from [0, 0, 0, 1]: float32 rounding of composed poses is ~1e-6; a scale or shear of 0.1 % is refused.
RIGID_TOLERANCE = 1e-3

#: Pixels of one render (cameras x height x width): the kernels index them in int32.
MAX_PIXELS = 2**31 - 1

#: Camera x Gaussian pairs of one render: the depth sort holds 2 keys per pair in one int32-indexed array.
MAX_PAIRS = 2**30 - 1


def check_image_size(width, height) -> tuple[int, int]:
    """Width and height must be positive integers (any numbers.Integral, numpy's included, not bool);
    returns them as Python ints (kernel launches take Python scalars as they are)."""
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value <= 0:
            raise ValueError(f"{name} must be a positive int, got {value!r}")
    return int(width), int(height)


def check_clip_distances(near, far) -> tuple[float, float]:
    """near and far must be reals (numpy's included, not bool) with 0 < near < far; returns them as floats."""
    if not all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in (near, far)) or not 0 < near < far:
        raise ValueError(f"near and far must satisfy 0 < near < far, got near={near!r}, far={far!r}")
    return float(near), float(far)


def check_counts(num_cameras: int, num_gaussians: int, width: int, height: int) -> None:
    """The render must fit what the kernels index (MAX_PIXELS, MAX_PAIRS): refused before anything is
    allocated, instead of an allocator error or a machine out of memory."""
    pixels = num_cameras * width * height
    if pixels > MAX_PIXELS:
        raise ValueError(f"width x height x cameras = {width} x {height} x {num_cameras} = {pixels} pixels exceed the "
                         f"renderer's limit of 2**31 - 1 (it indexes pixels in int32); render a smaller image or "
                         "fewer cameras at a time")
    pairs = num_cameras * num_gaussians
    if pairs > MAX_PAIRS:
        raise ValueError(f"means and camera_from_world: {num_gaussians} Gaussians x {num_cameras} cameras = {pairs} "
                         "pairs exceed the renderer's limit of 2**30 - 1 (its depth sort indexes them in int32); "
                         "render fewer cameras at a time")


def host_values(t: torch.Tensor) -> list | None:
    """The values of a CPU tensor as (nested) Python lists, or None for a tensor on a GPU: reading those
    would wait for its stream on every render, so their values are not checked. For the few values of a
    pose or a K, lists and Python arithmetic cost less than numpy's or torch's per-call overhead."""
    return t.tolist() if t.device.type == "cpu" else None


def _camera_name(name: str, batched: bool, index: int) -> str:
    return f"{name}[{index}]" if batched else name


def _pose_problem(pose: list) -> str | None:
    """What is wrong with one [4, 4] pose (nested lists) as a rigid transform, or None (also for a pose
    with a non-finite entry, which is a rule, not an error: it culls every Gaussian)."""
    (a0, a1, a2, _), (b0, b1, b2, _), (c0, c1, c2, _), last = pose
    if not all(math.isfinite(v) for row in pose for v in row):
        return None
    if max(abs(last[0]), abs(last[1]), abs(last[2]), abs(last[3] - 1.0)) > RIGID_TOLERANCE:
        return f"its last row is {last}, not [0, 0, 0, 1]"
    off = max(abs(a0 * a0 + b0 * b0 + c0 * c0 - 1.0), abs(a1 * a1 + b1 * b1 + c1 * c1 - 1.0),
              abs(a2 * a2 + b2 * b2 + c2 * c2 - 1.0), abs(a0 * a1 + b0 * b1 + c0 * c1),
              abs(a0 * a2 + b0 * b2 + c0 * c2), abs(a1 * a2 + b1 * b2 + c1 * c2))  # |R^T R - I|
    if off > RIGID_TOLERANCE:
        return (f"its rotation block is not a rotation (largest |R^T R - I| entry {off:.3g} > {RIGID_TOLERANCE:g}: "
                "scaled, sheared or singular)")
    if a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0) < 0:
        return "its rotation block is a reflection (determinant -1)"
    return None


def check_poses(camera_from_world: torch.Tensor, batched: bool) -> None:
    """Each [4, 4] of camera_from_world ([C, 4, 4]) must be rigid: its rotation block orthonormal within
    RIGID_TOLERANCE with determinant +1, its last row [0, 0, 0, 1]. A pose with a non-finite entry is
    not refused (it culls every Gaussian, docs/wsplat.md), nor is a CUDA tensor's (see host_values).

    Raises:
        ValueError: naming camera_from_world (and the camera of a batch) and what is wrong.
    """
    poses = host_values(camera_from_world)
    for c, pose in enumerate(poses or ()):
        problem = _pose_problem(pose)
        if problem is not None:
            raise ValueError(f"{_camera_name('camera_from_world', batched, c)}: {problem}; camera_from_world must be "
                             "a rigid transform (p_camera = camera_from_world @ p_world)")


def check_intrinsics(cameras: list, batched: bool) -> None:
    """Each K of `cameras` ([C][3][3] values) must be a pinhole matrix [[fx, 0, cx], [0, fy, cy],
    [0, 0, 1]]: finite, with positive focal lengths and zero skew.

    Raises:
        ValueError: naming K (and the camera of a batch) and what is wrong.
    """
    for c, k in enumerate(cameras):
        name = _camera_name("K", batched, c)
        if not all(math.isfinite(v) for row in k for v in row):
            raise ValueError(f"{name} must be finite, got {k}")
        if not (k[0][0] > 0 and k[1][1] > 0):
            raise ValueError(f"{name} must have positive focal lengths K[0, 0] and K[1, 1], got {k[0][0]:g} and "
                             f"{k[1][1]:g}")
        if k[0][1] != 0 or k[1][0] != 0:
            raise ValueError(f"{name} must have zero skew (K[0, 1] == K[1, 0] == 0): the renderer is a pinhole "
                             "without skew")
        if k[2] != [0.0, 0.0, 1.0]:
            raise ValueError(f"{name}: its last row is {k[2]}, not [0, 0, 1] (a pinhole matrix)")


def check_background(background: torch.Tensor) -> None:
    """The background colour must be finite (checked for a CPU tensor, see host_values)."""
    values = host_values(background)
    if values is not None and not all(math.isfinite(v) for v in values):
        raise ValueError(f"background must be finite, got {values}")
