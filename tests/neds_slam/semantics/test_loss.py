"""The semantic loss terms: unlabeled pixels carry nothing, class balancing weighs as stated."""

import math

import torch
import torch.nn.functional as F

from neds_slam.semantics.codec import CodeBookDecoder
from neds_slam.semantics.loss import code_book_l1, label_color_l1, labelled_cross_entropy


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


def test_code_book_l1_by_hand():
    """Mean |code - point of its label| over labelled pixels and channels; unlabeled rows get no gradient."""
    points = torch.tensor([[0.5, 0.5], [0.1, 0.9], [0.9, 0.1]])
    codes = torch.tensor([[0.2, 0.7], [0.0, 0.0], [0.9, 0.4]], requires_grad=True)
    labels = torch.tensor([1, 0, 2])
    loss = code_book_l1(codes, points, labels)
    assert math.isclose(float(loss.detach()), (0.1 + 0.2 + 0.0 + 0.3) / 4, rel_tol=1e-6)
    loss.backward()
    assert torch.equal(codes.grad[1], torch.zeros(2))


def _fuse_one_code(loss_of, labels: torch.Tensor, decoder: CodeBookDecoder, steps: int = 600) -> torch.Tensor:
    """One Gaussian's code seen by views whose labels disagree, optimised as the map's Adam does (lr 0.0025,
    kept in [0, 1]) from the centre of the code cube, one view per step in a fixed shuffled order."""
    code = torch.full((1, decoder.code_dim), 0.5, requires_grad=True)
    optimiser = torch.optim.Adam([code], lr=0.0025)
    for step in range(steps):
        label = labels[step % len(labels)][None]
        optimiser.zero_grad()
        loss_of(code, label).backward()
        optimiser.step()
        with torch.no_grad():
            code.clamp_(0.0, 1.0)
    return code.detach()[0]


def test_code_book_l1_settles_on_the_majority_class_point():
    """Seven views say class 2, three say class 5 (a view-inconsistent head): under the L1 the code ends on
    class 2's point (its median), well inside class 2's region; under the cross-entropy (label smoothing
    0.1, as in mapping) it ends a fifth or more of the way to the other class's point (about 0.3 here), near
    the boundary, where one more wrong view or a blend flips it."""
    decoder = CodeBookDecoder(3, 8, layout="sphere")
    labels = torch.tensor([2, 5, 2, 2, 5, 2, 2, 5, 2, 2])
    start = decoder.points[0]
    by_l1 = _fuse_one_code(lambda c, y: code_book_l1(c, decoder.points, y), labels, decoder)
    by_ce = _fuse_one_code(lambda c, y: labelled_cross_entropy(decoder(c), y, label_smoothing=0.1), labels, decoder)
    a, b = decoder.points[2], decoder.points[5]
    assert float((by_l1 - a).norm()) < 0.1 * decoder.spacing
    assert int(decoder.classes(by_l1[None])[0]) == 2
    # How far along a -> b each code lies (0 at a's point, 0.5 at the boundary's middle).
    along = lambda code: float(((code - a) @ (b - a)) / (b - a).square().sum())
    assert along(by_l1) < 0.05 and along(by_ce) > 0.2
    assert float((start - a).norm()) > 0.1  # the codes did move from the centre


def test_code_book_l1_against_alpha_times_the_point():
    """With the render's alpha, the target is alpha x the point: a half-transparent pixel whose Gaussians
    all hold their class's point (rendered 0.5 p) costs nothing, where against p alone it would pull the
    codes out to p / 0.5. Alpha gets no gradient from the term."""
    points = torch.tensor([[0.5, 0.5], [0.2, 0.8]])
    labels = torch.tensor([1, 1])
    alpha = torch.tensor([0.5, 1.0], requires_grad=True)
    rendered = alpha.detach()[:, None] * points[1]
    assert float(code_book_l1(rendered, points, labels, alpha).detach()) == 0.0
    assert float(code_book_l1(rendered, points, labels)) > 0.1
    shifted = (rendered + 0.1).requires_grad_(True)
    code_book_l1(shifted, points, labels, alpha).backward()
    assert alpha.grad is None and float(shifted.grad.abs().sum()) > 0
