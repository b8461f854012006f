"""A frame downsampled for coarse-to-fine tracking: the coarse level's colour, depth and intrinsics.

Tracking on a frame downsampled by an integer factor costs about 1 / factor^2 of a full-resolution
iteration and sees each residual averaged over a block, which smooths the loss over the pose: its first
iterations reach the pose's basin cheaply, and the full-resolution iterations then refine it.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

# The depth level is ICP's too (slam's shared level, where loop verification reaches it); its names stay here.
from neds_slam.slam.depth_icp import DEPTH_EDGE_RATIO, _check_factor, depth_level  # noqa: F401


def coarse_frame(color: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
                 factor: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The frame downsampled by `factor` in each direction, with the intrinsics that go with it.

    The image is cropped at its right and bottom to a multiple of `factor` (which moves no pixel centre),
    then each factor x factor block becomes one pixel: colour is the block's mean; depth is the block's
    mean where every pixel of the block has a depth and the block holds no depth edge (see
    DEPTH_EDGE_RATIO), else 0 (invalid). Pixel centres sit at integers at both levels, as in
    `neds_slam.datasets.image_io.scale_intrinsics`: cx' + 0.5 = (cx + 0.5) / factor.

    Args:
        color: [H, W, 3] RGB in [0, 1].
        depth: [H, W] depth in metres, 0 where invalid.
        K: [3, 3] pinhole intrinsics in pixels at H x W.
        factor: the integer downsampling factor (>= 1; 1 returns the inputs).

    Returns:
        (color [H // factor, W // factor, 3], depth [H // factor, W // factor], K [3, 3]).
    """
    _check_factor(factor, depth)
    if factor == 1:
        return color, depth, K
    coarse_depth, coarse_K = depth_level(depth, K, factor)
    height, width = depth.shape
    crop_h, crop_w = height - height % factor, width - width % factor
    image = color[:crop_h, :crop_w].permute(2, 0, 1).unsqueeze(0)
    coarse_color = F.avg_pool2d(image, factor).squeeze(0).permute(1, 2, 0).contiguous()
    return coarse_color, coarse_depth, coarse_K
