"""The radix sort of a render's keys, called on torch buffers without making wp.arrays for them."""

from __future__ import annotations

import threading

import torch
import warp as wp

from .launcher import WARP_SCALARS, thread_cuda_stream

_cuda_sort_lock = threading.Lock()
"""Warp's sort runs on its device's current stream, which is shared by every thread: a CUDA sort sets it
to the calling thread's torch stream for the call, one thread at a time."""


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
    if not device.is_cuda:
        wp.utils.radix_sort_pairs(_SortBuffer(keys, device), _SortBuffer(values, device), count, 0, end_bit)
        return
    with _cuda_sort_lock, wp.ScopedStream(thread_cuda_stream(device), sync_enter=False, sync_exit=False):
        wp.utils.radix_sort_pairs(_SortBuffer(keys, device), _SortBuffer(values, device), count, 0, end_bit)
