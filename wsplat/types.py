"""Typed results of the renderer."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class RenderOutput:
    """Everything one render produces. Shapes gain a leading [C] when cameras are batched.

    Attributes:
        color: [H, W, 3] composited colour, sum_i w_i c_i + T_final * background.
        depth: [H, W] sum_i w_i z_i in metres (camera z), NOT normalised by alpha (the paper's Eq. 3);
            divide by alpha for the expected surface depth.
        alpha: [H, W] silhouette, sum_i w_i = 1 - T_final, in [0, 1].
        features: [H, W, D] composited features, or None when no features were given.
        visibility: [N] float32, each Gaussian's largest blend weight w_i over the image (no gradient).
        radii_px: [N] int32, half-size in pixels of the screen box where the Gaussian can reach
            alpha >= 1/255 (within its 3-sigma ellipse), rounded up; 0 when it reaches no tile of the image.
    """

    color: torch.Tensor
    depth: torch.Tensor
    alpha: torch.Tensor
    features: torch.Tensor | None
    visibility: torch.Tensor
    radii_px: torch.Tensor
