"""The semantic terms of the mapping loss (the paper's Eq. 8, lambda_s times one of these) and of SCFF's
2D training. Unlabeled pixels (class 0) carry no loss and no gradient."""

from __future__ import annotations

import torch
import torch.nn.functional as F

from neds_slam.evaluation.semantic import UNLABELED


def labelled_cross_entropy(logits: torch.Tensor, labels: torch.Tensor, *, balanced: bool = False,
                           label_smoothing: float = 0.0, present_classes_only: bool = False) -> torch.Tensor:
    """Mean cross-entropy over the pixels whose label is not UNLABELED (0 when there are none).

    Written without boolean indexing or host reads (a weight per pixel, zero where unlabeled), so on a
    GPU it never waits for the device in the middle of a mapping iteration.

    Args:
        logits: [P, num_classes].
        labels: [P] int64 class ids.
        balanced: weigh each class by 1 / sqrt(its pixel count) among these pixels (normalised to a mean
            weight of 1 per pixel), so a vase of 200 pixels is not drowned by 20,000 of wall.
        label_smoothing: the target puts this much mass evenly on the classes (those present, with
            `present_classes_only`), so the loss is minimal at finite logits (codes need not run into a
            corner of [0, 1]^3).
        present_classes_only: the softmax runs over the classes these pixels hold, so classes absent from
            this batch get no gradient: a decoder trained keyframe by keyframe does not forget a class
            that the latest keyframes do not show (it did: the room's ceiling, seen only early, had no
            region of the code cube left at the end of a run).
    """
    labelled = (labels != UNLABELED).to(logits.dtype)
    counts = torch.zeros(logits.shape[1], dtype=logits.dtype, device=logits.device)
    counts.scatter_add_(0, labels, labelled)
    weights = labelled * counts.clamp_min(1.0).rsqrt()[labels] if balanced else labelled
    if present_classes_only:
        present = counts > 0
        log_p = F.log_softmax(logits.masked_fill(~present, -1e4), dim=1)
        nll = -log_p.gather(1, labels[:, None])[:, 0]
        uniform = -(log_p * present).sum(dim=1) / present.sum().clamp_min(1)
        per_pixel = (1.0 - label_smoothing) * nll + label_smoothing * uniform
    else:
        per_pixel = F.cross_entropy(logits, labels, reduction="none", label_smoothing=label_smoothing)
    return (per_pixel * weights).sum() / weights.sum().clamp_min(1e-12)


def label_color_l1(rendered: torch.Tensor, target: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Mean L1 between rendered label colours [H, W, 3] and the head's label colours [H, W, 3] over
    labelled pixels (SGS-SLAM's semantic term; the Base_S row)."""
    weights = (labels != UNLABELED).to(rendered.dtype)[..., None]  # no mask indexing: no host read on a GPU
    return ((rendered - target).abs() * weights).sum() / (rendered.shape[-1] * weights.sum()).clamp_min(1.0)


def code_book_l1(rendered: torch.Tensor, points: torch.Tensor, labels: torch.Tensor,
                 alpha: torch.Tensor | None = None) -> torch.Tensor:
    """Mean L1 between rendered codes [P, D] and the code-book points [num_classes, D] of the head's labels
    [P] over labelled pixels; with the render's alpha [P], against alpha x the point.

    Why alpha: a composited code is sum_i w_i c_i with sum_i w_i = alpha, so where alpha < 1 (thin objects,
    edges) Gaussians that all hold p render alpha p, and an L1 to p alone pushes their codes out to p /
    alpha, towards another class's point (the room's vase drifted to the bin's). Against alpha p, the
    residual is sum_i w_i (c_i - p): zero when every Gaussian holds p. Alpha is taken as given (detached):
    the semantic term does not move opacities to fit codes.

    Why not the cross-entropy: a Gaussian seen by views that disagree settles, under the cross-entropy of
    a sharp decoder, just beside the boundary of the two classes (where the softmax matches the views'
    shares), so a blend or one more wrong view flips it. The L1's optimum is the per-channel median of
    the views' points: on the point of the class most views give. No class weights: each view's
    pixel is one vote (class balancing weighs a view's rare, often wrong, regions up).
    """
    weights = (labels != UNLABELED).to(rendered.dtype)[:, None]  # no mask indexing: no host read on a GPU
    target = points[labels] if alpha is None else alpha.detach()[:, None] * points[labels]
    return ((rendered - target).abs() * weights).sum() / (rendered.shape[-1] * weights.sum()).clamp_min(1.0)
