"""The radix sort of a render's keys, called on torch buffers without making wp.arrays for them."""

from __future__ import annotations

import torch
import warp as wp

from .launcher import WARP_SCALARS, device_stream_of_thread


class _SortBuffer:
    """What wp.utils.radix_sort_pairs reads of its arrays (device, dtype, size, contiguity, address), for a
    contiguous int32 or float32 torch tensor: a wp.from_torch array costs ~25 us to make, four a render."""

    __slots__ = ("device", "dtype", "size", "ptr", "_tensor")
    is_contiguous = True

    def __init__(self, t: torch.Tensor, device):
        if not t.is_contiguous() or t.dtype not in WARP_SCALARS:
            raise ValueError(f"sort buffers are contiguous int32 or float32 tensors, got {t.dtype} {tuple(t.stride())}")
        self.device = device
        self.dtype = WARP_SCALARS[t.dtype]
        self.size = t.numel()
        self.ptr = t.data_ptr()
        self._tensor = t


def radix_sort_pairs(keys: torch.Tensor, values: torch.Tensor, count: int, device, end_bit: int | None = None) -> None:
    """Sorts keys[:count] and values[:count] by key in place on the current stream (both hold 2 * count:
    the sort's scratch), looking at key bits below `end_bit` only (None: all)."""
    # Warp's sort takes no stream: it runs on the device's current stream (and keeps its scratch per
    # stream), which is set to this thread's for the call, with no other thread able to change it meanwhile.
    with device_stream_of_thread(device):
        wp.utils.radix_sort_pairs(_SortBuffer(keys, device), _SortBuffer(values, device), count, 0, end_bit)
