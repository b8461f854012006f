"""Semantic segmentation quality: mean intersection-over-union over the classes present in the ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

# Every loader here stores "unlabeled" as class 0 (Replica's undefined, ScanNet's unannotated, the
# synthetic room's void), so that is what is ignored unless told otherwise.
UNLABELED = 0


@dataclass(frozen=True)
class MiouResult:
    """Mean IoU.

    Attributes:
        miou: Mean of per_class over the classes present in the ground truth, in [0, 1].
        per_class: class id -> IoU = |pred == c and gt == c| / |pred == c or gt == c| over the
            non-ignored ground-truth pixels, for each class present in the ground truth.
    """

    miou: float
    per_class: dict[int, float]


def _as_int64(name: str, labels: np.ndarray | torch.Tensor) -> np.ndarray:
    array = labels.detach().cpu().numpy() if isinstance(labels, torch.Tensor) else np.asarray(labels)
    if not np.issubdtype(array.dtype, np.integer):
        raise ValueError(f"{name} must hold integer class ids, got {array.dtype}")
    if array.ndim not in (2, 3):
        raise ValueError(f"{name} must be [H, W] or [B, H, W], got shape {array.shape}")
    return array.astype(np.int64)


class MiouAccumulator:
    """mIoU over many frames: a confusion matrix added to frame by frame (the frames' pixels pooled, as
    `miou` of the stacked frames would count them).

    Args:
        num_classes: every id must be in [0, num_classes).
        ignore_index: ground-truth id left out of every count.
    """

    def __init__(self, num_classes: int, *, ignore_index: int | None = UNLABELED):
        self.num_classes = int(num_classes)
        self.ignore_index = ignore_index
        self.confusion = np.zeros((self.num_classes, self.num_classes), np.int64)

    def add(self, pred: np.ndarray | torch.Tensor, gt: np.ndarray | torch.Tensor) -> None:
        """Count one frame's (or batch's) pixels: int [H, W] or [B, H, W] predicted and true ids."""
        p, g = _as_int64("pred", pred), _as_int64("gt", gt)
        if p.shape != g.shape:
            raise ValueError(f"pred {p.shape} and gt {g.shape} differ in shape")
        keep = np.ones(g.shape, bool) if self.ignore_index is None else g != self.ignore_index
        p, g = p[keep], g[keep]
        if p.size == 0:
            return
        if min(p.min(), g.min()) < 0:
            raise ValueError("class ids must be non-negative")
        if max(p.max(), g.max()) >= self.num_classes:
            raise ValueError(f"class id {int(max(p.max(), g.max()))} is not below num_classes={self.num_classes}")
        size = self.num_classes
        self.confusion += np.bincount(g * size + p, minlength=size * size).reshape(size, size)

    @property
    def empty(self) -> bool:
        return int(self.confusion.sum()) == 0

    def result(self) -> MiouResult:
        """The mean and per-class IoU over the classes present in the ground truth so far."""
        if self.empty:
            raise ValueError("gt has no labelled pixel (all ignored)")
        confusion = self.confusion
        intersection = np.diag(confusion)
        union = confusion.sum(axis=0) + confusion.sum(axis=1) - intersection
        present = np.flatnonzero(confusion.sum(axis=1) > 0)
        per_class = {int(c): float(intersection[c] / union[c]) for c in present}
        return MiouResult(miou=float(np.mean(list(per_class.values()))), per_class=per_class)


def miou(
    pred: np.ndarray | torch.Tensor,
    gt: np.ndarray | torch.Tensor,
    *,
    num_classes: int | None = None,
    ignore_index: int | None = UNLABELED,
) -> MiouResult:
    """Mean IoU over the classes present in the ground truth.

    Args:
        pred: int [H, W] or [B, H, W] predicted class ids.
        gt: int, same shape, ground-truth class ids.
        num_classes: If given, every id must be in [0, num_classes).
        ignore_index: Ground-truth id whose pixels are left out of every count (None keeps all pixels).

    Returns:
        The mean and the per-class IoUs.
    """
    p, g = _as_int64("pred", pred), _as_int64("gt", gt)
    if p.shape != g.shape:
        raise ValueError(f"pred {p.shape} and gt {g.shape} differ in shape")
    if p.size and min(p.min(), g.min()) < 0:
        raise ValueError("class ids must be non-negative")
    size = int(max(p.max(initial=0), g.max(initial=0))) + 1
    if num_classes is not None:
        if size > num_classes:
            raise ValueError(f"class id {size - 1} is not below num_classes={num_classes}")
        size = num_classes
    accumulator = MiouAccumulator(size, ignore_index=ignore_index)
    accumulator.add(p, g)
    return accumulator.result()
