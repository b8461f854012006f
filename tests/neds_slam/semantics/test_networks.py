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
