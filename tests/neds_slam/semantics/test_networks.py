"""SCFF, the code encoder and decoder: shapes, ranges, windows, and the palette's decoding."""

import pytest
import torch

from neds_slam.semantics.codec import CodeDecoder, CodeEncoder
from neds_slam.semantics.palette import label_colors, nearest_label, palette
from neds_slam.semantics.scff import FUSED_CHANNELS, ScffNetwork


@pytest.mark.parametrize("semantic, spatial", [(384, True), (384, False), (None, True)])
def test_scff_output_shape(semantic, spatial):
    """F32 has 32 channels at the frame's size, whatever the features' grid and which branches exist."""
    net = ScffNetwork(semantic, spatial)
    f_df = torch.randn(semantic, 3, 4) if semantic else None
    f_ds = torch.rand(1, 40, 54) if spatial else None
    assert net(f_df, f_ds, (40, 54)).shape == (FUSED_CHANNELS, 40, 54)


def test_scff_needs_an_input():
    """Neither branch is a configuration error, not a network of nothing."""
    with pytest.raises(ValueError, match="SCFF needs"):
        ScffNetwork(None, False)


def test_scff_window_matches_the_frame_inside():
    """A training window's F32 equals the frame's F32 away from the window's border (3x3 padding)."""
    torch.manual_seed(0)
    net = ScffNetwork(16, True)
    f_df, f_ds = torch.randn(16, 4, 5), torch.rand(1, 30, 40)
    full = net(f_df, f_ds, (30, 40))
    window = net(f_df, f_ds, (30, 40), crop=(5, 7, 12, 20))
    assert window.shape == (FUSED_CHANNELS, 12, 20)
    torch.testing.assert_close(window[:, 2:-2, 2:-2], full[:, 7:15, 9:25], atol=1e-5, rtol=1e-5)


def test_encoder_codes_are_in_unit_interval():
    """The encoder's sigmoid keeps every code in (0, 1), even for large inputs."""
    codes = CodeEncoder(3)(1e3 * torch.randn(500, FUSED_CHANNELS))
    assert codes.shape == (500, 3)
    assert float(codes.min()) >= 0.0 and float(codes.max()) <= 1.0


def test_decoder_never_predicts_unlabeled():
    """Decoded classes skip class 0 even when its logit is the largest."""
    decoder = CodeDecoder(3, 5)
    with torch.no_grad():
        decoder.net[-1].bias.copy_(torch.tensor([100.0, 0.0, 1.0, 0.0, 0.0]))
    classes = decoder.classes(torch.rand(7, 11, 3))
    assert classes.shape == (7, 11)
    assert bool((classes == 2).all())


def test_palette_round_trip_and_unlabeled_black():
    """Every class's palette colour decodes back to it; class 0 is black; ids out of range are errors."""
    labels = torch.arange(41).view(1, 41)
    colors = label_colors(labels, 41)
    assert torch.equal(colors[0, 0], torch.zeros(3))
    assert torch.equal(nearest_label(colors[:, 1:], 41), labels[:, 1:])
    assert len({tuple(c) for c in palette(41).round(3).tolist()}) == 41
    with pytest.raises(ValueError, match="ids must be in"):
        label_colors(torch.tensor([41]), 41)


@pytest.mark.parametrize("code_dim, num_classes", [(3, 16), (3, 41), (2, 6), (8, 41)])
def test_code_book_points_are_spread_inside_the_sigmoids_range(code_dim, num_classes):
    """Unlabeled sits at the centre, the labelled classes on a sphere about it: every point in [0.1, 0.9],
    no two closer than the stated spacing, which is at least half what evenly spread points would get."""
    from neds_slam.semantics.codec import CODE_BOOK_RADIUS, code_book_points

    points, spacing = code_book_points(code_dim, num_classes, layout="sphere")
    assert points.shape == (num_classes, code_dim)
    torch.testing.assert_close(points[0], torch.full((code_dim,), 0.5))
    radii = (points[1:] - 0.5).norm(dim=1)
    torch.testing.assert_close(radii, torch.full_like(radii, CODE_BOOK_RADIUS), atol=1e-5, rtol=0)
    assert float(points.min()) >= 0.1 - 1e-6 and float(points.max()) <= 0.9 + 1e-6
    distances = torch.cdist(points.double(), points.double()) + 10 * torch.eye(num_classes)
    assert float(distances.min()) == pytest.approx(spacing, abs=1e-5)
    if code_dim == 3:  # the area each of n points gets on the sphere, as a disc's diameter
        even = 2 * CODE_BOOK_RADIUS * (4 / (num_classes - 1)) ** 0.5
        assert spacing >= 0.5 * min(even, CODE_BOOK_RADIUS)


@pytest.mark.parametrize("layout", ["sphere", "palette"])
def test_code_book_is_deterministic_and_decodes_each_point_to_its_class(layout):
    """The same points on every call (a saved map decodes the same later); each labelled point decodes
    to its own class with near-certain softmax, and the logits' gradient reaches the codes."""
    from neds_slam.semantics.codec import CodeBookDecoder, code_book_points

    first, _ = code_book_points(3, 16, layout=layout)
    decoder = CodeBookDecoder(3, 16, layout=layout)
    assert torch.equal(decoder.points, first) and list(decoder.parameters()) == []
    assert torch.equal(decoder.classes(first[1:]), torch.arange(1, 16))
    probabilities = torch.softmax(decoder(first), dim=1)
    assert float(probabilities.diagonal().min()) > 0.999
    codes = torch.rand(20, 3, requires_grad=True)
    decoder(codes)[:, 3].sum().backward()
    assert float(codes.grad.abs().sum()) > 0


def test_code_book_decoder_matches_squared_distances():
    """Its logits are minus the squared distances to the points over 2 sigma^2 (the matrix-product form
    against the direct one)."""
    from neds_slam.semantics.codec import CodeBookDecoder

    decoder = CodeBookDecoder(3, 13, layout="sphere")
    codes = torch.rand(50, 3)
    direct = -decoder.inverse_two_sigma_sq * (codes[:, None] - decoder.points[None]).square().sum(-1)
    torch.testing.assert_close(decoder(codes), direct, atol=1e-3, rtol=1e-5)


def test_palette_code_book_is_the_label_colours_and_3d_only():
    """The palette layout's points are Base_S's label colours (class 0 black), its spacing their smallest
    distance; other dimensions and unknown layouts are refused with the way out named."""
    from neds_slam.semantics.codec import code_book_points

    points, spacing = code_book_points(3, 41, layout="palette")
    assert torch.equal(points, torch.from_numpy(palette(41)))
    distances = torch.cdist(points.double(), points.double()) + 10 * torch.eye(41)
    assert spacing == pytest.approx(float(distances.min()), abs=1e-6) and spacing > 0.03
    with pytest.raises(ValueError, match="sphere layout"):
        code_book_points(4, 16, layout="palette")
    with pytest.raises(ValueError, match="unknown code book layout 'cube'"):
        code_book_points(3, 16, layout="cube")


@pytest.mark.parametrize("code_dim, num_classes, want", [(3, 16, "palette"), (3, 20, "palette"), (3, 24, "sphere"),
                                                         (3, 41, "sphere"), (4, 16, "sphere"), (2, 6, "sphere")])
def test_auto_layout_takes_the_palette_only_while_its_colours_stay_spread(code_dim, num_classes, want):
    """auto: the palette for 3-d codes while its closest colours are at least half the sphere's spacing (the
    room's 16 classes), the sphere beyond (ScanNet's 41, where the palette's closest colours are 0.04
    apart) and for other dimensions; explicit layouts are kept as given."""
    from neds_slam.semantics.codec import PALETTE_MIN_SPACING_SHARE, code_book_points, resolve_layout

    assert resolve_layout("auto", code_dim, num_classes) == want
    if code_dim == 3:
        share = code_book_points(3, num_classes, layout="palette")[1] / code_book_points(3, num_classes, layout="sphere")[1]
        assert (share >= PALETTE_MIN_SPACING_SHARE) == (want == "palette")
    assert resolve_layout("sphere", 3, 16) == "sphere" and resolve_layout("palette", 3, 41) == "palette"
