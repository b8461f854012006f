"""Segmentation heads S_head: where each frame's class labels come from.

Every head returns int64 [H, W] class ids at the frame's (downscaled) size, 0 = unlabeled (ignored by the
loss and the metrics). `gt` reads the dataset's labels; `pred` reads label PNGs that any 2D model wrote
offline; `noisy` simulates a view-inconsistent head over the GT labels (docs/semantics.md: the model).
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from neds_slam.configs import NoisyHeadConfig, SemanticHead, SemanticsConfig
from neds_slam.datasets.base import Frame
from neds_slam.datasets.errors import DatasetError
from neds_slam.datasets.image_io import read_labels, resize_nearest
from neds_slam.semantics.frame_files import PerFrameFiles

#: Classes of the synthetic room that a 2D model plausibly confuses with each other (by name).
SYNTHETIC_CONFUSIONS = {
    "floor": ("rug",), "rug": ("floor",), "wall": ("door", "picture"), "ceiling": ("wall",),
    "table": ("cabinet", "chair"), "chair": ("sofa", "table"), "sofa": ("chair",), "cabinet": ("bookshelf", "table"),
    "bookshelf": ("cabinet",), "lamp": ("vase",), "bin": ("vase",), "ball": ("vase",), "vase": ("ball", "bin"),
    "picture": ("wall",), "door": ("wall", "cabinet"),
}


class LabelHead(Protocol):
    """A source of per-frame class labels."""

    #: Whether the labels are simulated (said wherever they are used).
    simulated: bool

    def labels(self, frame: Frame) -> np.ndarray:
        """int64 [H, W] class ids at the frame's size (0 = unlabeled)."""
        ...


def check_label_range(labels: np.ndarray, num_classes: int, source: Path | str) -> np.ndarray:
    """`labels` if every id is in [0, num_classes), else a DatasetError naming `source`."""
    if labels.size and labels.min() < 0:
        raise DatasetError(Path(source), f"class id {int(labels.min())} is negative")
    if labels.size and labels.max() >= num_classes:
        raise DatasetError(Path(source), f"class id {int(labels.max())} is not below the class count {num_classes} "
                                         "(set semantics.num_classes or fix classes.json)")
    return labels


class GroundTruthHead:
    """The dataset's own labels (frame.semantics)."""

    simulated = False

    def __init__(self, dataset, num_classes: int):
        if not dataset.has_semantics:
            raise DatasetError(dataset.root, "semantics.head is 'gt' but the dataset has no label images "
                                             f"(the {dataset.layout} layout reads them from {label_folder_hint(dataset.layout)})")
        self.num_classes = num_classes
        self._root = dataset.root

    def labels(self, frame: Frame) -> np.ndarray:
        if frame.semantics is None:
            raise DatasetError(self._root, f"frame {frame.index} has no label image")
        return check_label_range(frame.semantics, self.num_classes, f"{self._root} (labels of frame {frame.index})")


def label_folder_hint(layout: str) -> str:
    """Where a layout's GT label images live (for error messages)."""
    return {"replica": "semantic_class/semantic_class_<i>.png, semantic_ids/ or semantic/",
            "synthetic": "semantic/semantic<i>.png", "scannet": "label-filt/<i>.png",
            "own": "semantic/<name>.png", "tum": "nowhere: TUM RGB-D has no labels"}.get(layout, "semantic/")


class PredictedHead:
    """Label PNGs written offline by any 2D model: `<root>/semantic_pred/<frame index>.png`, one channel,
    8 or 16 bit, at the frame's native size or any size (resized to the frame with nearest-neighbour)."""

    simulated = False

    def __init__(self, dataset, num_classes: int):
        self.num_classes = num_classes
        self.files = PerFrameFiles(Path(dataset.root) / "semantic_pred", (".png",),
                                   "one label PNG per frame from a 2D segmentation model", dataset.source_indices)

    def check_files(self, dataset) -> None:
        """Decode every frame's label PNG once before the run: a bad file, or an id at or above the class
        count, stops it before its first frame (it was found when its frame was reached)."""
        for index in dataset.source_indices:
            path = self.files.path(index)
            check_label_range(read_labels(path), self.num_classes, path)

    def labels(self, frame: Frame) -> np.ndarray:
        path = self.files.path(frame.index)
        labels = read_labels(path)
        if labels.shape != (frame.height, frame.width):
            labels = resize_nearest(labels, frame.width, frame.height)
        return check_label_range(labels, self.num_classes, path)


class NoisyHead:
    """A seeded, view-inconsistent simulated head over the GT labels (a stand-in for Mask2Former).

    Per frame, with a generator seeded by (config.seed, frame index), three corruptions in order:
    1. each object (an instance of instance/ where the dataset has instance maps, else a class) takes
       one of its class's confusable classes with probability `object_flip_probability`;
    2. `region_flips` discs of radius `region_radius_fraction` x the image diagonal flip to confusable
       classes;
    3. pixels within `boundary_px` (at 320 px of width, scaled) of a class boundary take the label of the
       image shifted by that distance in a random direction (misplaced boundaries).
    Unlabeled GT pixels stay unlabeled. The confusable classes are SYNTHETIC_CONFUSIONS for the synthetic
    room's class names, else two partner classes per class drawn once from the seed.
    """

    simulated = True

    def __init__(self, dataset, num_classes: int, config: NoisyHeadConfig, class_names: dict[int, str]):
        self.gt = GroundTruthHead(dataset, num_classes)
        self.config = config
        self.num_classes = num_classes
        self.confusions = confusion_table(num_classes, class_names, config.seed)
        instance_dir = Path(dataset.root) / "instance"
        self.instances = (PerFrameFiles(instance_dir, (".png",), "instance id images", dataset.source_indices)
                          if instance_dir.is_dir() else None)

    def labels(self, frame: Frame) -> np.ndarray:
        gt = self.gt.labels(frame)
        objects = gt
        if self.instances is not None:
            objects = read_labels(self.instances.path(frame.index))
            if objects.shape != gt.shape:
                objects = resize_nearest(objects, frame.width, frame.height)
        rng = np.random.default_rng([self.config.seed, frame.index])
        labels = self._flip_objects(gt, objects, rng)
        labels = self._flip_regions(labels, rng)
        labels = self._shift_boundaries(labels, rng)
        labels[gt == 0] = 0
        return labels

    def _confuse(self, class_id: int, rng: np.random.Generator) -> int:
        partners = self.confusions.get(int(class_id), ())
        return int(partners[rng.integers(len(partners))]) if partners else int(class_id)

    def _flip_objects(self, gt: np.ndarray, objects: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        labels = gt.copy()
        for obj in np.unique(objects):
            where = objects == obj
            flip = rng.random() < self.config.object_flip_probability
            if not flip:
                continue
            classes, counts = np.unique(gt[where], return_counts=True)
            labels[where] = self._confuse(int(classes[np.argmax(counts)]), rng)
        return labels

    def _flip_regions(self, labels: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        height, width = labels.shape
        radius = self.config.region_radius_fraction * float(np.hypot(height, width))
        rows, cols = np.ogrid[:height, :width]
        out = labels.copy()
        for _ in range(self.config.region_flips):
            cy, cx = rng.uniform(0, height), rng.uniform(0, width)
            disc = (rows - cy) ** 2 + (cols - cx) ** 2 <= radius ** 2
            for class_id in np.unique(labels[disc]):
                out[disc & (labels == class_id)] = self._confuse(int(class_id), rng)
        return out

    def _shift_boundaries(self, labels: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        height, width = labels.shape
        reach = self.config.boundary_px * width / 320.0
        steps = int(round(reach))
        if steps < 1:
            return labels
        angle = rng.uniform(0, 2 * np.pi)
        dy, dx = int(round(reach * np.sin(angle))), int(round(reach * np.cos(angle)))
        # Shifted with edge replication (np.roll would wrap the far border's labels in).
        padded = np.pad(labels, ((abs(dy), abs(dy)), (abs(dx), abs(dx))), mode="edge")
        shifted = padded[abs(dy) - dy: abs(dy) - dy + height, abs(dx) - dx: abs(dx) - dx + width]
        edges = np.zeros(labels.shape, np.uint8)
        edges[:, 1:] |= (labels[:, 1:] != labels[:, :-1]).astype(np.uint8)
        edges[1:, :] |= (labels[1:, :] != labels[:-1, :]).astype(np.uint8)
        band = cv2.dilate(edges, np.ones((2 * steps + 1, 2 * steps + 1), np.uint8)) > 0
        out = labels.copy()
        out[band] = shifted[band]
        return out


def confusion_table(num_classes: int, class_names: dict[int, str], seed: int) -> dict[int, tuple[int, ...]]:
    """Class id -> the class ids a simulated head confuses it with (class 0 is never a partner)."""
    by_name = {name: class_id for class_id, name in class_names.items()}
    table: dict[int, tuple[int, ...]] = {}
    rng = np.random.default_rng([seed, 7])
    for class_id in range(1, num_classes):
        name = class_names.get(class_id)
        named = SYNTHETIC_CONFUSIONS.get(name, ()) if name else ()
        partners = tuple(by_name[n] for n in named if n in by_name and 0 < by_name[n] < num_classes)
        if not partners and num_classes > 2:
            others = [c for c in range(1, num_classes) if c != class_id]
            partners = tuple(int(c) for c in rng.choice(others, size=min(2, len(others)), replace=False))
        table[class_id] = partners
    return table


def make_head(config: SemanticsConfig, dataset, num_classes: int, class_names: dict[int, str]) -> LabelHead:
    """The head `config.head` names, opened over `dataset` (its files checked now)."""
    if config.head is SemanticHead.GT:
        return GroundTruthHead(dataset, num_classes)
    if config.head is SemanticHead.PRED:
        return PredictedHead(dataset, num_classes)
    return NoisyHead(dataset, num_classes, config.noisy, class_names)
