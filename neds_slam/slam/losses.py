"""The photometric and geometric losses of tracking (the paper's Eq. 10) and mapping.

Rendered depth is wsplat's un-normalised sum z_i w_i (Eq. 3); it is compared with the measured depth only
where the silhouette says the map covers the pixel (tracking) or where the sensor has a depth (mapping).
"""

from __future__ import annotations

import torch

from neds_slam.evaluation.image import ssim


def depth_noise_weights(depth: torch.Tensor) -> torch.Tensor:
    """Per-pixel weights [H, W] of the depth residual for a sensor whose noise grows as depth squared.

    A structured-light or stereo sensor (Kinect v1, RealSense) measures disparity, so its depth error grows
    roughly as z^2 (Khoshelham and Elberink 2012); L1 residuals weighted by 1 / z^2 count every pixel by its
    expected noise. The weights are (z_median / z)^2: 1 at the frame's median valid depth, so the depth
    term keeps its scale against the colour term. 0 where the depth is invalid.

    Args:
        depth: [H, W] measured depth in metres, 0 where invalid.
    """
    valid = depth > 0
    # nanmedian over the masked image: no host read (no any(), no boolean indexing), so a mapping loop
    # on the GPU stays free of synchronisations; all-invalid gives NaN, which the where() drops.
    median = torch.nanmedian(torch.where(valid, depth, torch.full_like(depth, float("nan"))))
    return torch.where(valid, (median / depth.clamp_min(1e-6)) ** 2, torch.zeros_like(depth))


def tracking_loss(rendered_color: torch.Tensor, rendered_depth: torch.Tensor, rendered_alpha: torch.Tensor,
                  color: torch.Tensor, depth: torch.Tensor, *, silhouette_threshold: float,
                  color_weight: float, depth_weight: float, normalise_depth: bool = False) -> torch.Tensor:
    """Sum over masked pixels of color_weight |C - C_gt|_1 + depth_weight |D - D_gt|.

    The mask M holds pixels with a measured depth (> 0) and a silhouette above `silhouette_threshold`
    (the map is trusted there); it carries no gradient. With `normalise_depth`, D is the rendered depth
    divided by the silhouette (the blend's mean depth) rather than the raw sum z w.

    Args:
        rendered_color: [H, W, 3] rendered RGB.
        rendered_depth: [H, W] rendered depth (sum z w, metres).
        rendered_alpha: [H, W] rendered silhouette.
        color: [H, W, 3] measured RGB in [0, 1].
        depth: [H, W] measured depth in metres, 0 where invalid.

    Returns:
        A scalar tensor.
    """
    mask = (depth > 0) & (rendered_alpha.detach() > silhouette_threshold)
    if normalise_depth:
        rendered_depth = rendered_depth / rendered_alpha.clamp_min(1e-6)
    zero = torch.zeros((), dtype=rendered_depth.dtype, device=rendered_depth.device)
    # where(), not a product with the mask: an excluded pixel must not leak a NaN into the sum.
    depth_term = torch.where(mask, (rendered_depth - depth).abs(), zero)
    color_term = torch.where(mask, (rendered_color - color).abs().sum(dim=-1), zero)
    return color_weight * color_term.sum() + depth_weight * depth_term.sum()


def mapping_loss(rendered_color: torch.Tensor, rendered_depth: torch.Tensor, color: torch.Tensor,
                 depth: torch.Tensor, *, color_weight: float, depth_weight: float, l1_weight: float) -> torch.Tensor:
    """color_weight [l1_weight L1(C) + (1 - l1_weight)(1 - SSIM(C))] + depth_weight L1(D), means over pixels
    (`l1_weight` is the config's `mapping.ssim_lambda`).

    The color terms cover the whole image; the depth term covers the pixels with a measured depth.

    Args:
        rendered_color: [H, W, 3] rendered RGB.
        rendered_depth: [H, W] rendered depth (sum z w, metres).
        color: [H, W, 3] measured RGB in [0, 1].
        depth: [H, W] measured depth in metres, 0 where invalid.

    Returns:
        A scalar tensor.
    """
    valid = depth > 0
    zero = torch.zeros((), dtype=rendered_depth.dtype, device=rendered_depth.device)
    depth_l1 = torch.where(valid, (rendered_depth - depth).abs(), zero).sum() / valid.sum().clamp_min(1)
    color_l1 = (rendered_color - color).abs().mean()
    color_term = l1_weight * color_l1
    if l1_weight < 1.0:
        color_term = color_term + (1.0 - l1_weight) * (1.0 - ssim(rendered_color, color))
    return color_weight * color_term + depth_weight * depth_l1
