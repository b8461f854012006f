"""The Spatially Consistent Feature Fusion network (SCFF): F_df and F_ds to 32 fused channels per pixel.

F_df (C channels, 384 for DINOv2 ViT-S) goes through three 3x3 convolutions to 256, 128 and 16 channels;
F_ds (1 channel, relative depth) through one 3x3 convolution to 16; the two are concatenated and a last 3x3
convolution gives F32. Interpretation (docs/semantics.md): the F_df convolutions run at the features' own
grid (DINOv2's 14-pixel patches hold no finer detail; at 1200 x 680 the 384 -> 256 convolution would cost
~700 GFLOP per frame at full resolution) and their 16 channels are upsampled bilinearly to the frame,
where the spatial branch and the fusion run per pixel. Without F_df or F_ds (the ablation's rows), that
branch is absent and the fusion convolution takes the other's 16 channels.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

FUSED_CHANNELS = 32
BRANCH_CHANNELS = 16


class ScffNetwork(nn.Module):
    """SCFF.

    Args:
        semantic_channels: channels C of F_df, or None without semantic features.
        spatial: whether F_ds (one channel) is an input.
    """

    def __init__(self, semantic_channels: int | None, spatial: bool):
        super().__init__()
        if semantic_channels is None and not spatial:
            raise ValueError("SCFF needs semantic features, a spatial feature or both")
        self.semantic = None
        if semantic_channels is not None:
            self.semantic = nn.Sequential(
                nn.Conv2d(semantic_channels, 256, 3, padding=1), nn.ReLU(inplace=True),
                nn.Conv2d(256, 128, 3, padding=1), nn.ReLU(inplace=True),
                nn.Conv2d(128, BRANCH_CHANNELS, 3, padding=1), nn.ReLU(inplace=True))
        self.spatial = nn.Sequential(nn.Conv2d(1, BRANCH_CHANNELS, 3, padding=1), nn.ReLU(inplace=True)) if spatial else None
        branches = int(self.semantic is not None) + int(self.spatial is not None)
        self.fuse = nn.Conv2d(branches * BRANCH_CHANNELS, FUSED_CHANNELS, 3, padding=1)

    def forward(self, semantic_features: torch.Tensor | None, spatial_feature: torch.Tensor | None,
                size: tuple[int, int], crop: tuple[int, int, int, int] | None = None) -> torch.Tensor:
        """F32 [32, H, W] from F_df [C, h, w] (any grid) and F_ds [1, H, W]; `size` = (H, W).

        With `crop` = (top, left, height, width), only that window of F32 is computed (training draws
        windows: the per-pixel layers then cost a window's pixels, not the frame's)."""
        top, left, rows, cols = crop if crop is not None else (0, 0, *size)
        parts = []
        if self.semantic is not None:
            if semantic_features is None:
                raise ValueError("semantic_features: this SCFF network takes F_df")
            x = self.semantic(semantic_features[None])
            x = F.interpolate(x, size=size, mode="bilinear", align_corners=False)
            parts.append(x[..., top:top + rows, left:left + cols])
        if self.spatial is not None:
            if spatial_feature is None or tuple(spatial_feature.shape[-2:]) != tuple(size):
                raise ValueError(f"spatial_feature: expected [1, {size[0]}, {size[1]}]")
            parts.append(self.spatial(spatial_feature[None, :, top:top + rows, left:left + cols]))
        return self.fuse(torch.cat(parts, dim=1))[0]
