"""Reading rendered views as classes: one-hot compositing of each Gaussian's class against decoding the
composited code, on the fixed code book where a blend of two codes decodes as a third class."""

import pytest
import torch

import wsplat
from neds_slam.semantics.codec import CodeBookDecoder
from neds_slam.semantics.readout import classes_of_weights, one_hot_present


def test_one_hot_over_present_classes_only():
    channels, present = one_hot_present(torch.tensor([7, 2, 7, 40]))
    assert present.tolist() == [2, 7, 40]
    assert channels.tolist() == [[0, 1, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    empty, none = one_hot_present(torch.zeros(0, dtype=torch.int64))
    assert empty.shape == (0, 1) and none.tolist() == [0]


def test_classes_of_weights_takes_the_largest_and_checks_channels():
    present = torch.tensor([3, 5])
    composited = torch.tensor([[[0.2, 0.7], [0.6, 0.1]]])
    assert classes_of_weights(composited, present).tolist() == [[5, 3]]
    with pytest.raises(ValueError, match="expected 2 channels"):
        classes_of_weights(torch.zeros(1, 1, 3), present)


def _blend_that_decodes_as_a_third_class(decoder: CodeBookDecoder) -> tuple[int, int, int]:
    """Classes (a, b, c) of the code book, c != a, b, with c the nearest labelled class to the midpoint of
    a's and b's points."""
    points = decoder.points
    for a in range(1, decoder.num_classes):
        for b in range(a + 1, decoder.num_classes):
            c = int(decoder.classes(0.5 * (points[a] + points[b])[None])[0])
            if c not in (a, b):
                return a, b, c
    raise AssertionError("no pair's midpoint decodes as a third class")


def test_gaussian_classes_readout_never_invents_a_class_at_a_boundary(device):
    """Two nearly opaque Gaussians side by side, each at the code-book point of its class, overlap in the
    middle of the image. Decoding the composited code there gives a class neither holds (so does the
    fading edge, where the code is scaled by alpha < 1); compositing their one-hot classes gives one of the
    two wherever they are seen."""
    decoder = CodeBookDecoder(3, 12, layout="sphere").to(device)
    a, b, c = _blend_that_decodes_as_a_third_class(decoder)
    means = torch.tensor([[-0.05, 0.0, 1.0], [0.05, 0.0, 1.0]], device=device)
    opacities = torch.full((2,), 0.99, device=device)
    colors = torch.full((2, 3), 0.5, device=device)
    radii = torch.full((2,), 0.1, device=device)
    codes = decoder.points[[a, b]].contiguous()
    K = torch.tensor([[60.0, 0, 16], [0, 60.0, 8], [0, 0, 1]], device=device)
    pose = torch.eye(4, device=device)

    def render(features):
        return wsplat.render(means, opacities, colors, pose, K, 32, 16, radii=radii, features=features)

    seen = render(codes).alpha > 0.5
    by_code = decoder.classes(render(codes).features)[seen]
    channels, present = one_hot_present(decoder.classes(codes))
    by_weight = classes_of_weights(render(channels).features, present)[seen]
    assert (by_code == c).any()  # the failure the readout removes
    assert set(by_weight.unique().tolist()) == {a, b}
