"""One fixed colour per class id, for render grids, videos and SGS-SLAM-style label colours (Base_S).

Class 0 is "unlabeled" in every loader, map and metric of this project; it is drawn black.
"""

from __future__ import annotations

import colorsys

import numpy as np
import torch

from neds_slam.evaluation.semantic import UNLABELED

__all__ = ["UNLABELED", "label_colors", "nearest_label", "palette"]


def palette(num_classes: int) -> np.ndarray:
    """float32 [num_classes, 3] RGB in [0, 1]: black for class 0, then well-separated hues.

    Hues step by the golden angle so neighbouring ids differ strongly; three saturation/value levels
    alternate so that ids 20 apart still differ (ScanNet's NYU40 has 41 ids).
    """
    if num_classes < 1:
        raise ValueError(f"num_classes: must be >= 1, got {num_classes}")
    colors = np.zeros((num_classes, 3), np.float32)
    levels = ((0.85, 0.95), (0.55, 0.8), (0.95, 0.6))
    for class_id in range(1, num_classes):
        hue = (class_id * 0.618033988749895) % 1.0
        saturation, value = levels[class_id % 3]
        colors[class_id] = colorsys.hsv_to_rgb(hue, saturation, value)
    return colors


def label_colors(labels: np.ndarray | torch.Tensor, num_classes: int) -> np.ndarray | torch.Tensor:
    """Colour images [..., 3] of class-id images [...] (numpy in, numpy out; torch in, torch out).

    Ids outside [0, num_classes) are an error (a label image from another class list)."""
    table = palette(num_classes)
    if isinstance(labels, torch.Tensor):
        if labels.numel() and (int(labels.min()) < 0 or int(labels.max()) >= num_classes):
            raise ValueError(f"labels: ids must be in [0, {num_classes}), got {int(labels.min())}..{int(labels.max())}")
        return torch.from_numpy(table).to(labels.device)[labels]
    labels = np.asarray(labels)
    if labels.size and (labels.min() < 0 or labels.max() >= num_classes):
        raise ValueError(f"labels: ids must be in [0, {num_classes}), got {labels.min()}..{labels.max()}")
    return table[labels]


def nearest_label(colors: torch.Tensor, num_classes: int) -> torch.Tensor:
    """Class ids [...] of the palette colours nearest to `colors` [..., 3] (class 0 excluded): how a
    rendered label colour is read back as a class (SGS-SLAM's decoding)."""
    table = torch.from_numpy(palette(num_classes)[1:]).to(colors.device, colors.dtype)
    flat = colors.reshape(-1, 3)
    distances = torch.cdist(flat, table)
    return (distances.argmin(dim=1) + 1).reshape(colors.shape[:-1])
