"""Scoring a run's semantics: the final map's decoded renders and the head's own labels against the GT.

`miou` is the rendered-and-decoded labels of the final map at the estimated poses against the dataset's
ground-truth labels, pixels pooled over the evaluated frames, unlabeled GT pixels ignored; `miou_head` is
the head's labels against the same GT on the same frames, pooled the same way, so a reader sees what
fusion added; `miou_head_per_frame` is the mean of the head's per-frame mIoUs, as a 2D model's mIoU is
usually quoted (the paper's 52.4 for Mask2Former on ScanNet); `miou_2d` is the 2D networks' own prediction
(SCFF, encoder and decoder on the frame's features, without the map) against the same GT, so a class lost
by the map is told apart from one the networks never learned.
"""

from __future__ import annotations

import numpy as np
import torch

from neds_slam.evaluation.semantic import MiouAccumulator, miou
from neds_slam.semantics.fusion import SemanticSystem


class SemanticEvaluation:
    """Accumulates mIoU of the decoded renders and of the head, frame by frame.

    Args:
        system: the run's semantic system (head, decoder, class names).
        has_ground_truth: whether the dataset has GT labels (else the metrics are null, with the reason).
    """

    def __init__(self, system: SemanticSystem, *, has_ground_truth: bool):
        self.system = system
        self.has_ground_truth = has_ground_truth
        self.fused = MiouAccumulator(system.num_classes)
        self.head = MiouAccumulator(system.num_classes)
        self.predicted = MiouAccumulator(system.num_classes)
        self.head_per_frame: list[float] = []

    def decode(self, rendered: torch.Tensor, present: torch.Tensor | None = None) -> np.ndarray:
        """int64 [H, W] classes of one rendered view's channels [H, W, K], those of the system's
        `readout_channels` (whose `present` it takes)."""
        return self.system.readout_labels(rendered, present).cpu().numpy()

    def add(self, frame, decoded: np.ndarray, head: np.ndarray, predicted: np.ndarray | None = None) -> None:
        """Count one evaluated frame: its decoded render, the head's labels and the 2D networks' prediction
        (None: not made, as for label colours) against its GT labels."""
        if not self.has_ground_truth or frame.semantics is None:
            return
        if not (frame.semantics != 0).any():
            return
        self.fused.add(decoded, frame.semantics)
        self.head.add(head, frame.semantics)
        if predicted is not None:
            self.predicted.add(predicted, frame.semantics)
        self.head_per_frame.append(miou(head, frame.semantics, num_classes=self.system.num_classes).miou)

    def metrics(self) -> dict:
        """miou, miou_per_class (by class name), miou_head, and miou_note when they are null."""
        config = self.system.config
        source = {"head": config.head.value, "features": config.features.value, "spatial": config.spatial.value,
                  "representation": config.representation.value, "encoder": config.encoder,
                  "gaussian_dim": self.system.gaussian_dim, "code_book": self.system.code_book_layout,
                  "simulated": self.system.simulated_inputs}
        out = {"miou": None, "miou_per_class": None, "miou_confusions": None, "miou_head": None, "miou_head_per_frame": None,
               "miou_2d": None, "miou_2d_per_class": None, "semantic_source": source}
        if not self.has_ground_truth:
            out["miou_note"] = "the dataset has no ground-truth labels to score against"
        elif self.fused.empty:
            out["miou_note"] = "no evaluated frame has a labelled ground-truth pixel"
        else:
            fused = self.fused.result()
            names = self.system.class_names
            out["miou_confusions"] = top_confusions(self.fused.confusion, names)
            out.update(miou=fused.miou, miou_head=self.head.result().miou,
                       miou_head_per_frame=float(np.mean(self.head_per_frame)),
                       miou_per_class={names.get(c, str(c)): iou for c, iou in fused.per_class.items()})
            if not self.predicted.empty:
                predicted = self.predicted.result()
                out.update(miou_2d=predicted.miou,
                           miou_2d_per_class={names.get(c, str(c)): iou for c, iou in predicted.per_class.items()})
        return out


TOP_CONFUSIONS = 5


def top_confusions(confusion: np.ndarray, names: dict[int, str], count: int = TOP_CONFUSIONS) -> list[dict]:
    """The `count` largest mistakes of a confusion matrix [true, predicted] (pixels): each the true and the
    predicted class's names and the share of the true class's pixels taken, largest share first."""
    totals = confusion.sum(axis=1)
    shares = confusion / np.maximum(totals, 1)[:, None]
    np.fill_diagonal(shares, 0.0)
    shares[0] = 0.0  # unlabeled ground truth is never scored
    order = np.argsort(shares, axis=None)[::-1][:count]
    found = []
    for flat in order:
        true, predicted = np.unravel_index(flat, shares.shape)
        if shares[true, predicted] <= 0:
            break
        found.append({"true": names.get(int(true), str(true)), "predicted": names.get(int(predicted), str(predicted)),
                      "share": float(shares[true, predicted])})
    return found
