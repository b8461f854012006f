"""The radix sort of a render's keys, called on torch buffers."""

from __future__ import annotations

import torch
import warp as wp

from . import launcher
from . import warp_internals as _internals
from .launcher import WARP_SCALARS, device_stream_of_thread


def _sort_input(t: torch.Tensor, device):
    """What radix_sort_pairs takes for a contiguous int32 or float32 tensor: on the packed path a
    duck-typed buffer (warp_internals.SortBuffer), else a wp.array sharing the tensor's memory."""
    if not t.is_contiguous() or t.dtype not in WARP_SCALARS:
        raise ValueError(f"sort buffers are contiguous int32 or float32 tensors, got {t.dtype} {tuple(t.stride())}")
    if launcher.launch_path() == "packed":
        return _internals.SortBuffer(t, device, WARP_SCALARS[t.dtype])
    return wp.from_torch(t, requires_grad=False)


def radix_sort_pairs(keys: torch.Tensor, values: torch.Tensor, count: int, device, end_bit: int | None = None) -> None:
    """Sorts keys[:count] and values[:count] by key in place on the current stream (both hold 2 * count:
    the sort's scratch), looking at key bits below `end_bit` only (None: all)."""
    # Warp's sort takes no stream: it runs on the device's current stream (and keeps its scratch per
    # stream), which is set to this thread's for the call, with no other thread able to change it meanwhile.
    with device_stream_of_thread(device):
        wp.utils.radix_sort_pairs(_sort_input(keys, device), _sort_input(values, device), count, 0, end_bit)
