"""Checks of the public API's arguments: clear errors naming the argument, before any kernel runs."""

from __future__ import annotations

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


def check_image_size(width, height) -> None:
    """Width and height must be positive Python ints."""
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            raise ValueError(f"{name} must be a positive int, got {value!r}")


def check_intrinsics(K: torch.Tensor) -> None:
    """K must be a pinhole matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with positive focal lengths.

    Only checked on CPU tensors, since reading a CUDA tensor's values would stall the stream.
    """
    if K.device.type != "cpu":
        return
    if not bool(torch.all(K[:, 0, 0] > 0) and torch.all(K[:, 1, 1] > 0)):
        raise ValueError("K must have positive focal lengths K[0, 0] and K[1, 1]")
    if bool(torch.any(K[:, 0, 1] != 0) or torch.any(K[:, 1, 0] != 0)):
        raise ValueError("K must have zero skew (K[0, 1] == K[1, 0] == 0): the renderer is a pinhole without skew")
