"""A second simulated view-inconsistent segmentation head, written as `semantic_pred/` files.

The `noisy` head (heads.NoisyHead) flips whole objects to confusable classes, discs, and misplaced
boundaries. This one is independent of it, so that a claim about fusing noisy labels is not a claim about
one noise model: per frame, with a generator seeded by (seed, frame index),
1. the image is cut into `cells` Voronoi cells around random centres, and each cell, with probability
   `cell_flip_probability`, has each class inside it replaced by a class drawn uniformly from the others;
2. each pixel, with probability `pixel_flip_probability`, takes a uniformly drawn class.
Unlabeled GT pixels stay unlabeled. The files are read back by the `pred` head like any 2D model's output.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from neds_slam.evaluation.semantic import MiouAccumulator, miou


@dataclass(frozen=True)
class CellNoise:
    """The cell model's parameters (module docstring). The defaults give a per-frame mIoU of 0.52 (pooled 0.46)
    on the synthetic room at 160 x 120."""

    seed: int = 1
    cells: int = 24
    cell_flip_probability: float = 0.25
    pixel_flip_probability: float = 0.05


def cell_noise_labels(gt: np.ndarray, noise: CellNoise, frame_index: int, num_classes: int) -> np.ndarray:
    """The simulated head's int64 [H, W] labels of one frame from its GT labels gt [H, W] (0 = unlabeled)."""
    if num_classes < 3:
        raise ValueError(f"num_classes: the cell model needs at least two labelled classes, got {num_classes}")
    rng = np.random.default_rng([noise.seed, int(frame_index)])
    height, width = gt.shape
    centres = rng.uniform((0, 0), (height, width), size=(noise.cells, 2))
    rows, cols = np.mgrid[:height, :width]
    distance = (rows[None] - centres[:, 0, None, None]) ** 2 + (cols[None] - centres[:, 1, None, None]) ** 2
    cell = distance.argmin(axis=0)
    labels = gt.astype(np.int64).copy()
    for index in np.flatnonzero(rng.random(noise.cells) < noise.cell_flip_probability):
        inside = cell == index
        for class_id in np.unique(gt[inside]):
            if class_id == 0:
                continue
            other = int(rng.integers(1, num_classes - 1))
            labels[inside & (gt == class_id)] = other if other < class_id else other + 1  # any class but this one
    salt = rng.random(gt.shape) < noise.pixel_flip_probability
    labels[salt] = rng.integers(1, num_classes, size=int(salt.sum()))
    labels[gt == 0] = 0
    return labels


def write_cell_noise_predictions(dataset, noise: CellNoise, num_classes: int) -> dict:
    """Writes `<dataset root>/semantic_pred/<frame index>.png` (16-bit) for every frame of the opened
    dataset (which must have GT labels) and returns the head's mIoU against the GT: `miou` (pixels pooled)
    and `miou_per_frame` (the mean of per-frame mIoUs)."""
    folder = Path(dataset.root) / "semantic_pred"
    folder.mkdir(exist_ok=True)
    pooled, per_frame = MiouAccumulator(num_classes), []
    for position in range(len(dataset)):
        frame = dataset[position]
        if frame.semantics is None:
            raise ValueError(f"{dataset.root}: frame {frame.index} has no ground-truth labels to corrupt")
        labels = cell_noise_labels(frame.semantics, noise, frame.index, num_classes)
        if not cv2.imwrite(str(folder / f"{frame.index:06d}.png"), labels.astype(np.uint16)):
            raise OSError(f"{folder}: could not write {frame.index:06d}.png")
        pooled.add(labels, frame.semantics)
        per_frame.append(miou(labels, frame.semantics, num_classes=num_classes).miou)
    return {"miou": pooled.result().miou, "miou_per_frame": float(np.mean(per_frame))}
