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


def test_accumulator_pools_frames_like_the_stack():
    """Frames added one by one give the mIoU of the stacked frames, by hand: 2 frames, 3 classes."""
    from neds_slam.evaluation.semantic import MiouAccumulator

    gt = [np.array([[1, 1], [2, 0]]), np.array([[2, 2], [1, 1]])]
    pred = [np.array([[1, 2], [2, 1]]), np.array([[2, 1], [1, 1]])]
    acc = MiouAccumulator(3)
    for p, g in zip(pred, gt):
        acc.add(p, g)
    # class 1: gt pixels 4, pred (on non-ignored) 4, intersection 3 -> 3/5; class 2: gt 3, pred 3, inter 2 -> 2/4
    result = acc.result()
    assert result.per_class == {1: 3 / 5, 2: 2 / 4}
    assert result.miou == miou(np.stack(pred), np.stack(gt)).miou == (3 / 5 + 2 / 4) / 2


def test_small_map_decoded_against_hand_labels():
    """A two-colour wall of Gaussians, rendered and decoded by the nearest label colour, against hand
    labels with one column wrong: IoU by hand."""
    import torch

    import wsplat
    from neds_slam.semantics.palette import label_colors, nearest_label

    width, height = 8, 6
    K = torch.tensor([[8.0, 0, 3.5], [0, 8.0, 2.5], [0, 0, 1]])
    v, u = torch.meshgrid(torch.arange(height, dtype=torch.float32), torch.arange(width, dtype=torch.float32), indexing="ij")
    means = torch.stack([(u - 3.5) / 8.0 * 2.0, (v - 2.5) / 8.0 * 2.0, torch.full_like(u, 2.0)], -1).reshape(-1, 3)
    classes = torch.where(u < 4, 1, 2).reshape(-1)
    codes = label_colors(classes, 3).float()
    out = wsplat.render(means, torch.full((48,), 0.99), codes, torch.eye(4), K, width, height,
                        radii=torch.full((48,), 0.08), features=codes)
    decoded = nearest_label(out.features / out.alpha[..., None].clamp_min(1e-6), 3)
    assert torch.equal(decoded, classes.reshape(height, width))
    hand = classes.reshape(height, width).clone()
    hand[:, 3] = 2  # the hand labels put column 3 in class 2
    # class 1: pred 24 px, gt 18, inter 18 -> 18/24; class 2: pred 24, gt 30, inter 24 -> 24/30
    result = miou(decoded, hand)
    assert result.per_class == {1: 18 / 24, 2: 24 / 30}
