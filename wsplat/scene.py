"""What one render takes and gives: validated inputs, flattened images, and the inputs' gradients."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .kernels.constants import TILE_SIZE


@dataclass
class Scene:
    """Validated, contiguous float32 inputs of one render, all on one device.

    Attributes:
        means: [N, 3] world-frame centres, metres.
        radii: [N] isotropic standard deviations (metres), or None when scales/quats are given.
        scales: [N, 3] standard deviations (metres) along the rotated axes, or None.
        quats: [N, 4] wxyz rotations (not necessarily unit), or None.
        opacities: [N] in [0, 1].
        channels: [N, Ch] colours followed by features.
        camera_from_world: [C, 4, 4] world-to-camera transforms, OpenCV axes.
        intrinsics: [C, 4] (fx, fy, cx, cy) in pixels.
        background: [Ch] value behind the splats (zero for feature channels).
    """

    means: torch.Tensor
    radii: torch.Tensor | None
    scales: torch.Tensor | None
    quats: torch.Tensor | None
    opacities: torch.Tensor
    channels: torch.Tensor
    camera_from_world: torch.Tensor
    intrinsics: torch.Tensor
    background: torch.Tensor
    width: int
    height: int
    near: float
    far: float

    @property
    def num_gaussians(self) -> int:
        return self.means.shape[0]

    @property
    def num_cameras(self) -> int:
        return self.camera_from_world.shape[0]

    @property
    def num_channels(self) -> int:
        return self.channels.shape[1]

    @property
    def isotropic(self) -> bool:
        return self.radii is not None

    @property
    def tiles_x(self) -> int:
        return (self.width + TILE_SIZE - 1) // TILE_SIZE

    @property
    def tiles_per_camera(self) -> int:
        return self.tiles_x * ((self.height + TILE_SIZE - 1) // TILE_SIZE)


@dataclass
class Images:
    """Flattened per-pixel outputs: channels [C*H*W, Ch], depth, alpha [C*H*W]; per-Gaussian visibility
    [C*N] and radii_px [C*N]."""

    channels: torch.Tensor
    depth: torch.Tensor
    alpha: torch.Tensor
    visibility: torch.Tensor
    radii_px: torch.Tensor


@dataclass
class SceneGradients:
    """Gradients of the loss w.r.t. each Scene input (None where the input was None)."""

    means: torch.Tensor
    radii: torch.Tensor | None
    scales: torch.Tensor | None
    quats: torch.Tensor | None
    opacities: torch.Tensor
    channels: torch.Tensor
    camera_from_world: torch.Tensor
