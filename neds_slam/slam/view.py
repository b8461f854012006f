"""One RGB-D frame with its estimated pose, as mapping, pruning and the viewer see it (`View`)."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import torch


@dataclass(frozen=True, kw_only=True)
class View:
    """One RGB-D frame with its (estimated) pose, as mapping and pruning see it.

    Built by keyword only and changed with `dataclasses.replace`, so that a new per-frame field is added
    here alone: every field but `frame_index` and `camera_from_world` is a per-pixel image (or None), which
    `images_to` and `images_to_host` move without naming it.

    Attributes:
        frame_index: index of the frame in the sequence.
        color: [H, W, 3] RGB in [0, 1].
        depth: [H, W] metres, 0 = invalid.
        camera_from_world: [4, 4] the frame's estimated pose.
        labels: [H, W] int64 class ids per pixel (the segmentation head's, 0 = unlabeled), or None. (The
            semantic system itself is `Slam.semantics`; a frame's own ground truth is `Frame.semantics`.)
        codes: [H, W, D] float32 per-pixel semantic codes for new Gaussians (the current frame only;
            keyframes drop them), or None.
    """

    frame_index: int
    color: torch.Tensor
    depth: torch.Tensor
    camera_from_world: torch.Tensor
    labels: torch.Tensor | None = None
    codes: torch.Tensor | None = None

    def images(self) -> dict[str, torch.Tensor | None]:
        """The per-pixel fields by name (all but the frame index and the pose), in field order."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("frame_index", "camera_from_world")}

    def images_to(self, device: torch.device) -> "View":
        """This view with its images on `device` (itself when they are there already). Copies from pinned
        host memory are asynchronous on the current stream."""
        if self.depth.device == device:
            return self

        def move(t: torch.Tensor | None) -> torch.Tensor | None:
            return None if t is None else t.to(device, non_blocking=True)
        return replace(self, **{name: move(image) for name, image in self.images().items()})

    def images_to_host(self) -> "View":
        """This view with its images copied into pinned host memory (from a GPU; a CPU view keeps its
        images) and without its codes: a keyframe waiting for its next mapping window costs no GPU memory.

        Colour and depth share one pinned block: torch's pinned allocator rounds each block up to a power
        of two, so one 13 MB block (1200 x 680) takes 16.8 MB where two separate ones took 21 MB."""
        if self.depth.device.type != "cuda":
            return replace(self, codes=None)
        # The copies are ordered before any later use of the sources' memory on this stream.
        block = torch.empty(self.color.numel() + self.depth.numel(), dtype=torch.float32, pin_memory=True)
        color = block[: self.color.numel()].view(self.color.shape).copy_(self.color, non_blocking=True)
        depth = block[self.color.numel():].view(self.depth.shape).copy_(self.depth, non_blocking=True)
        # The other images (the head's labels) get a pinned block each: their dtypes differ.
        others = {name: _pinned_copy(image) for name, image in self.images().items() if name not in ("color", "depth", "codes")}
        return replace(self, color=color, depth=depth, codes=None, **others)


def _pinned_copy(t: torch.Tensor | None) -> torch.Tensor | None:
    """An asynchronous copy of `t` into pinned host memory (None stays None)."""
    if t is None:
        return None
    return torch.empty(t.shape, dtype=t.dtype, pin_memory=True).copy_(t, non_blocking=True)
