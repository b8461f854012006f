"""The coarse level of coarse-to-fine tracking: block means, invalid blocks, and intrinsics that agree with a
render at the coarse size."""

import pytest
import torch

import wsplat
from neds_slam.slam.front_end.pyramid import coarse_frame

from tests.neds_slam.slam_scenes import intrinsics, room_map


def test_blocks_average_colour_and_valid_depth():
    color = torch.arange(4 * 6 * 3, dtype=torch.float32).reshape(4, 6, 3) / 100.0
    depth = torch.full((4, 6), 2.0)
    depth[0, 0] = 2.02  # within the edge ratio: averaged
    depth[0, 3] = 0.0  # one invalid pixel makes its block invalid
    depth[2, 4] = 3.0  # a depth edge inside the block: invalid
    K = intrinsics(6, 4, 10.0)
    coarse_color, coarse_depth, _ = coarse_frame(color, depth, K, 2)
    assert coarse_color.shape == (2, 3, 3) and coarse_depth.shape == (2, 3)
    assert torch.allclose(coarse_color[1, 2], color[2:4, 4:6].reshape(-1, 3).mean(0))
    assert coarse_depth[0, 0].item() == pytest.approx(2.005)
    assert coarse_depth[0, 1].item() == 0.0
    assert coarse_depth[1, 2].item() == 0.0
    assert coarse_depth[1, 0].item() == pytest.approx(2.0)


def test_odd_sizes_are_cropped_and_intrinsics_keep_pixel_centres():
    color, depth = torch.rand(5, 7, 3), torch.full((5, 7), 1.5)
    K = torch.tensor([[10.0, 0.0, 3.0], [0.0, 12.0, 2.0], [0.0, 0.0, 1.0]])
    coarse_color, coarse_depth, coarse_K = coarse_frame(color, depth, K, 2)
    assert coarse_color.shape == (2, 3, 3) and coarse_depth.shape == (2, 3)
    # Pixel centres at integers: the fine pixels 0 and 1 (centre 0.5) make the coarse pixel 0.
    assert coarse_K[0, 0].item() == 5.0 and coarse_K[1, 1].item() == 6.0
    assert coarse_K[0, 2].item() == pytest.approx(1.25) and coarse_K[1, 2].item() == pytest.approx(0.75)


def test_coarse_intrinsics_agree_with_a_render_at_the_coarse_size(device):
    """The room rendered at 64 x 48 and downsampled matches the room rendered at 32 x 24 with the coarse K;
    the coarse K shifted by half a pixel (the wrong centre convention) matches measurably worse."""
    gmap = room_map(device=device)
    g = gmap.render_tensors()
    K = intrinsics(64, 48, device=device)
    pose = torch.eye(4, device=device)
    fine = wsplat.render(g.means, g.opacities, g.colors, pose, K, 64, 48, radii=g.radii)
    coarse_color, coarse_depth, coarse_K = coarse_frame(fine.color, fine.depth / fine.alpha.clamp_min(1e-6), K, 2)

    def error(K_used):
        out = wsplat.render(g.means, g.opacities, g.colors, pose, K_used, 32, 24, radii=g.radii)
        return float((out.color - coarse_color).abs().mean())

    shifted = coarse_K.clone()
    shifted[0, 2] += 0.5
    shifted[1, 2] += 0.5
    assert error(coarse_K) < 0.6 * error(shifted)
    assert bool((coarse_depth > 0).float().mean() > 0.9)


@pytest.mark.parametrize("factor", [0, 1.5, True])
def test_bad_factor_is_an_error_naming_it(factor):
    with pytest.raises(ValueError, match="factor"):
        coarse_frame(torch.rand(4, 4, 3), torch.ones(4, 4), torch.eye(3), factor)
