"""mIoU over classes present in the ground truth, against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from neds_slam.evaluation.semantic import miou


def test_hand_computed():
    """gt [1 1 2 2], pred [1 2 2 3]: IoU(1) = 1/2, IoU(2) = 1/3 (class 3 is absent from gt, not averaged)."""
    gt = np.array([[1, 1, 2, 2]])
    pred = np.array([[1, 2, 2, 3]])
    result = miou(pred, gt)
    assert result.per_class == pytest.approx({1: 1 / 2, 2: 1 / 3})
    assert result.miou == pytest.approx(5 / 12)


def test_ignore_index():
    """Pixels whose gt is the ignore index (0 by default) count for nothing; ignore_index=None keeps them."""
    gt = np.array([[0, 0, 1, 1]])
    pred = np.array([[1, 1, 1, 1]])
    assert miou(pred, gt).per_class == {1: 1.0}
    result = miou(pred, gt, ignore_index=None)
    assert result.per_class == {0: 0.0, 1: 0.5} and result.miou == pytest.approx(0.25)


def test_batched_torch_input_matches_hand_value():
    """A [B, H, W] torch batch pools the pixels of all images: IoU(1) = 2/3, IoU(2) = 1/2."""
    gt = torch.tensor([[[1, 1]], [[1, 2]]])
    pred = torch.tensor([[[1, 1]], [[2, 2]]])
    result = miou(pred, gt)
    assert result.per_class[1] == pytest.approx(2 / 3) and result.per_class[2] == pytest.approx(1 / 2)
    assert result.miou == pytest.approx((2 / 3 + 1 / 2) / 2)


def test_perfect_prediction():
    """Identical label maps give mIoU 1."""
    labels = np.random.default_rng(0).integers(1, 12, size=(2, 16, 16))
    assert miou(labels, labels).miou == 1.0


def test_errors():
    """Shape mismatch, float labels and ids beyond num_classes are errors."""
    gt = np.ones((2, 2), int)
    with pytest.raises(ValueError, match="differ in shape"):
        miou(np.ones((2, 3), int), gt)
    with pytest.raises(ValueError, match="integer"):
        miou(np.ones((2, 2)), gt)
    with pytest.raises(ValueError, match="num_classes"):
        miou(np.full((2, 2), 5), gt, num_classes=4)
