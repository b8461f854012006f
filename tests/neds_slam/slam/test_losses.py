"""Depth-noise weighting of the depth residual: hand-computed weights, and the weighted losses."""

import pytest
import torch

from neds_slam.slam.fused import fused_tracking_loss
from neds_slam.slam.losses import depth_noise_weights, tracking_loss


def test_depth_noise_weights_are_one_at_the_median_and_fall_as_depth_squared():
    depth = torch.tensor([[1.0, 2.0, 4.0], [0.0, 2.0, 2.0]])  # median of the valid five: 2 m
    weights = depth_noise_weights(depth)
    assert torch.allclose(weights, torch.tensor([[4.0, 1.0, 0.25], [0.0, 1.0, 1.0]]))
    assert torch.equal(depth_noise_weights(torch.zeros(2, 2)), torch.zeros(2, 2))


@pytest.mark.parametrize("loss_fn", [tracking_loss, fused_tracking_loss], ids=["torch", "fused"])
def test_weights_on_both_depths_weigh_each_residual(loss_fn):
    """Scaling both depths by w gives sum w |D_render - D| (hand-computed), with the same mask: a 2 cm
    error at 4 m counts a sixteenth of one at 1 m."""
    depth = torch.tensor([[1.0, 4.0], [2.0, 0.0]])
    rendered = depth + torch.tensor([[0.02, 0.02], [-0.04, 0.5]])
    alpha = torch.ones(2, 2)
    color = torch.zeros(2, 2, 3)
    weights = depth_noise_weights(depth)  # median 2 m: 4, 0.25, 1, 0
    loss = loss_fn(color, rendered * weights, alpha, color, depth * weights, silhouette_threshold=0.99,
                   color_weight=0.5, depth_weight=1.0)
    assert float(loss) == pytest.approx(4 * 0.02 + 0.25 * 0.02 + 1 * 0.04, rel=1e-5)
