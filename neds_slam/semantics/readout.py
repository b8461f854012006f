"""Reading a rendered view as one class per pixel by compositing each Gaussian's own class.

Decoding the composited code of a pixel (Eq. 4, then the decoder) reads a blend of two codes at a class
boundary, which can sit nearest a third class: with the fixed code book, wall/floor edges decoded as ball
or bookshelf (docs/semantics.md, "Issue 27: findings"). Compositing a one-hot of each Gaussian's decoded
class with the same weights and taking the largest gives a pixel only a class its Gaussians hold.
"""

from __future__ import annotations

import torch


def one_hot_present(classes: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """A one-hot of per-Gaussian classes over the classes present only (ScanNet's ids reach 40 and a
    user's far more: a column per id would cost memory and compositing time for nothing).

    Args:
        classes: [N] int64 class ids.

    Returns:
        (channels [N, K] float32, present [K] int64: the class id of each column, ascending). With N = 0,
        K = 1 and present holds 0 (unlabeled).
    """
    if classes.numel() == 0:
        return (torch.zeros(0, 1, device=classes.device),
                torch.zeros(1, dtype=torch.int64, device=classes.device))
    present, column = torch.unique(classes, return_inverse=True)
    return torch.nn.functional.one_hot(column, len(present)).float(), present


def classes_of_weights(composited: torch.Tensor, present: torch.Tensor) -> torch.Tensor:
    """[..., K] composited one-hot weights -> [...] int64 class of the largest weight (present[argmax])."""
    if composited.shape[-1] != present.numel():
        raise ValueError(f"composited: expected {present.numel()} channels (one per present class), "
                         f"got {composited.shape[-1]}")
    return present[composited.argmax(dim=-1)]


__all__ = ["classes_of_weights", "one_hot_present"]
