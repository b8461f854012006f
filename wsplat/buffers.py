"""One render's torch buffers, their lifetimes, and the Warp views its launches take of them.

Every buffer is a torch tensor sized from the counts of one render and handed to Warp zero-copy, so
torch's caching allocator reuses memory between renders without a device allocation. A buffer's lifetime
is said when it is made, not by the name it is later stored under:

- FORWARD_ONLY buffers (sort keys, scan scratch, per-Gaussian records) are freed when the forward ends
  (BufferArena.end_forward drops the arena's views of them; the launch sequence keeps them in locals);
- RENDER buffers (what the backward reads, and the images) live as long as the render: mapping renders
  several views before one backward, so a pending render must not hold its forward's scratch (~180 MB at
  3M Gaussians).

`forward_only_alive` reports any forward-only buffer still reachable after end_forward, which a test checks.
"""

from __future__ import annotations

import math
import weakref
from enum import Enum

import torch
import warp as wp

from . import launcher


class Lifetime(Enum):
    FORWARD_ONLY = "forward only"
    RENDER = "render"


FORWARD_ONLY = Lifetime.FORWARD_ONLY
RENDER = Lifetime.RENDER


def carve(flat: torch.Tensor, shapes: list[tuple[int, ...]]) -> list[torch.Tensor]:
    """Consecutive contiguous views of the given shapes over the 1-d tensor `flat` (exactly filled): one
    allocation for buffers that share a lifetime, since a render's host time is mostly small steps."""
    views, start = [], 0
    for shape in shapes:
        size = math.prod(shape)
        views.append(flat[start:start + size].view(shape))
        start += size
    if start != flat.numel():
        raise ValueError(f"carve: shapes {shapes} hold {start} elements, the buffer {flat.numel()}")
    return views


_absent_views: dict[tuple, tuple] = {}


def absent_view(like: torch.Tensor, cols: int, dtype) -> wp.array:
    """The kernel argument of an absent optional input: an empty array of the kernel's type on like's
    device, made once per device and type (no kernel reads it, and a CUDA allocation per render costs)."""
    key = (like.device, cols, dtype)
    entry = _absent_views.get(key)
    if entry is None:
        empty = like.new_empty((0, cols) if cols > 1 else (0,))
        entry = _absent_views[key] = (launcher.array_view(empty, dtype), empty)
    return entry[0]


class BufferArena:
    """Makes one render's buffers with their lifetimes, and caches the Warp views of any tensor the
    render launches with (its own buffers and the caller's inputs): a render passes ~70 views to its
    launches, many of the same buffers, and each costs microseconds to make."""

    def __init__(self, device: torch.device):
        self.device = device
        self._views: dict = {}
        self._forward_only: list[weakref.ref] = []
        self._forward_only_storages: set[int] = set()
        self._forward_ended = False

    # -- making buffers ---------------------------------------------------------------------------
    def empty(self, lifetime: Lifetime, *shape: int, dtype=torch.float32) -> torch.Tensor:
        """An uninitialised buffer of `shape` with the given lifetime."""
        return self._made(lifetime, torch.empty(shape, dtype=dtype, device=self.device))

    def zeros(self, lifetime: Lifetime, *shape: int, dtype=torch.float32) -> torch.Tensor:
        """A zero-filled buffer of `shape` with the given lifetime."""
        return self._made(lifetime, torch.zeros(shape, dtype=dtype, device=self.device))

    def zeros_parts(self, lifetime: Lifetime, shapes: dict[str, tuple[int, ...] | None]) -> dict[str, torch.Tensor | None]:
        """Zeroed float32 buffers of the given shapes (None stays None), carved out of one allocation: one
        fill instead of one per buffer."""
        present = {k: v for k, v in shapes.items() if v is not None}
        flat = self.zeros(lifetime, sum(math.prod(v) for v in present.values()))
        parts = dict(zip(present, carve(flat, list(present.values()))))
        return {k: parts.get(k) for k in shapes}

    def _made(self, lifetime: Lifetime, t: torch.Tensor) -> torch.Tensor:
        if lifetime is FORWARD_ONLY:
            if self._forward_ended:
                raise RuntimeError("a forward-only buffer was asked for after the forward ended")
            self._forward_only.append(weakref.ref(t))
            if t.numel():
                self._forward_only_storages.add(t.untyped_storage().data_ptr())
        return t

    # -- views --------------------------------------------------------------------------------------
    def view(self, t: torch.Tensor, dtype=None):
        """The kernel-argument view of `t` as `dtype` (None: its scalar type), made once per render."""
        # The tensor's own dtype too: carved buffers are viewed both as int32 and as float32.
        key = (t.data_ptr(), t.dtype, tuple(t.shape), t.stride(), dtype)
        entry = self._views.get(key)
        if entry is None:
            # Holds t, so that its address is not reused while the view is cached; and its storage's address.
            storage = t.untyped_storage().data_ptr() if t.numel() else None
            entry = self._views[key] = (launcher.array_view(t, dtype), t, storage)
        return entry[0]

    def optional_view(self, t: torch.Tensor | None, like: torch.Tensor, cols: int, dtype):
        """view(t, dtype), or for an absent input (None) the shared empty argument of its type."""
        return absent_view(like, cols, dtype) if t is None else self.view(t, dtype)

    # -- lifetimes ----------------------------------------------------------------------------------
    def end_forward(self) -> None:
        """Forgets the views of every forward-only buffer (and of slices of them), so that each is freed
        as soon as the launch sequence's locals go."""
        storages = self._forward_only_storages
        self._views = {key: entry for key, entry in self._views.items() if entry[2] not in storages}
        self._forward_ended = True

    def forward_only_alive(self) -> int:
        """How many forward-only buffers are still alive (0 once the forward's locals are gone)."""
        return sum(ref() is not None for ref in self._forward_only)
