"""The semantic loss terms: unlabeled pixels carry nothing, class balancing weighs as stated."""

import math

import torch
import torch.nn.functional as F

from neds_slam.semantics.loss import label_color_l1, labelled_cross_entropy


def test_unlabeled_pixels_carry_no_gradient():
    """Rows labelled 0 get exactly zero gradient; labelled rows get some."""
    logits = torch.randn(6, 4, requires_grad=True)
    labels = torch.tensor([0, 2, 0, 1, 3, 0])
    labelled_cross_entropy(logits, labels).backward()
    assert torch.equal(logits.grad[labels == 0], torch.zeros(3, 4))
    assert float(logits.grad[labels != 0].abs().sum()) > 0


def test_all_unlabeled_is_zero_with_a_graph():
    """A view with no labelled pixel adds 0 (and still backpropagates)."""
    logits = torch.randn(3, 4, requires_grad=True)
    loss = labelled_cross_entropy(logits, torch.zeros(3, dtype=torch.int64))
    loss.backward()
    assert float(loss.detach()) == 0.0 and torch.equal(logits.grad, torch.zeros(3, 4))


def test_balanced_weights_by_inverse_sqrt_count():
    """Balanced CE is the weighted mean with weight 1/sqrt(count) per class, computed by hand."""
    logits = torch.randn(5, 3)
    labels = torch.tensor([1, 1, 1, 1, 2])
    per = F.cross_entropy(logits, labels, reduction="none")
    w = torch.tensor([1 / 2] * 4 + [1.0])
    expected = (per * w).sum() / w.sum()
    torch.testing.assert_close(labelled_cross_entropy(logits, labels, balanced=True), expected)
    torch.testing.assert_close(labelled_cross_entropy(logits, labels), per.mean())
    assert not math.isclose(float(expected), float(per.mean()))


def test_label_color_l1_ignores_unlabeled():
    """The Base_S term averages |rendered - target| over labelled pixels only."""
    rendered = torch.zeros(2, 2, 3)
    target = torch.ones(2, 2, 3)
    labels = torch.tensor([[0, 1], [0, 0]])
    target[0, 0] = 100.0  # an unlabeled pixel's target must not count
    assert float(label_color_l1(rendered, target, labels)) == 1.0


def test_present_classes_only_spares_absent_classes():
    """With present_classes_only, logits of classes no pixel holds get no gradient; without, they do;
    and with one class present the loss reduces to the smoothed NLL over that class alone (0)."""
    logits = torch.randn(4, 5, requires_grad=True)
    labels = torch.tensor([1, 1, 3, 0])
    labelled_cross_entropy(logits, labels, present_classes_only=True, label_smoothing=0.1).backward()
    assert torch.equal(logits.grad[:, [0, 2, 4]], torch.zeros(4, 3))
    assert float(logits.grad[:3, [1, 3]].abs().sum()) > 0
    full = logits.detach().clone().requires_grad_(True)
    labelled_cross_entropy(full, labels).backward()
    assert float(full.grad[:, [0, 2, 4]].abs().sum()) > 0
    single = labelled_cross_entropy(torch.randn(3, 5), torch.tensor([2, 2, 2]), present_classes_only=True,
                                    label_smoothing=0.1)
    assert abs(float(single)) < 1e-6
