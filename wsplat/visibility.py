"""wsplat.visibility: which Gaussians each camera sees, without rendering images (no colours, no backward)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .rasterize import Rasterization
from .scene import Scene
from .render import _full_background, check_geometry

_no_channels: dict[str, torch.Tensor] = {}


@dataclass(frozen=True)
class VisibilityOutput:
    """What a visibility-only pass produces. Shapes gain a leading [C] when cameras are batched.

    Attributes:
        visibility: [N] float32, each Gaussian's largest blend weight w_i = alpha_i T_i over the image,
            exactly RenderOutput.visibility of the same render (occlusion-aware: a Gaussian behind an
            opaque surface gets ~0).
        radii_px: [N] int32, as RenderOutput.radii_px (0: the Gaussian reaches no tile of the image).
    """

    visibility: torch.Tensor
    radii_px: torch.Tensor


def _channels_placeholder(n: int, device: torch.device) -> torch.Tensor:
    """[n, 1] zeros standing in for the colours, which the projection checks for finiteness and nothing
    else reads in a visibility pass (grown and sliced, so repeated calls allocate nothing)."""
    key = str(device)
    held = _no_channels.get(key)
    if held is None or held.shape[0] < n:
        held = _no_channels[key] = torch.zeros(max(n, 1024), 1, dtype=torch.float32, device=device)
    return held[:n]


@torch.no_grad()
def visibility(
    means: torch.Tensor,
    opacities: torch.Tensor,
    camera_from_world: torch.Tensor,
    K: torch.Tensor,
    width: int,
    height: int,
    *,
    radii: torch.Tensor | None = None,
    scales: torch.Tensor | None = None,
    quats: torch.Tensor | None = None,
    near: float = 0.01,
    far: float = 1e4,
) -> VisibilityOutput:
    """Each Gaussian's visibility from one or several cameras, as `render` would report it, for a
    fraction of its cost: the same projection, binning and depth sort, then a compositing walk that only
    tracks transmittance (no colour, depth or silhouette images, no autograd). For view-based pruning,
    where many (virtual) cameras are checked and nothing is optimised.

    Args: as `wsplat.render` (means [N, 3] world metres, opacities [N], camera_from_world [4, 4] or
        [C, 4, 4] OpenCV axes, K [3, 3] or [C, 3, 3], radii [N] or scales [N, 3] with quats [N, 4], near
        and far in metres). Inputs are not differentiated.

    Returns:
        VisibilityOutput with visibility [N] and radii_px [N] ([C, N] when cameras are batched).

    Raises:
        ValueError: naming the argument, as `wsplat.render` (a wrong type, dtype, shape, device, combination,
            size past the limits, or for CPU tensors a pose that is not rigid or a K that is not a pinhole).
    """
    geometry = check_geometry(means, opacities, camera_from_world, K, width, height, radii, scales, quats, near, far)
    n = geometry.means.shape[0]
    num_cameras = geometry.camera_from_world.shape[0]
    device = geometry.device

    def contiguous(t):
        return None if t is None else t.detach().contiguous()

    scene = Scene(contiguous(geometry.means), contiguous(geometry.radii), contiguous(geometry.scales),
                  contiguous(geometry.quats), contiguous(geometry.opacities), _channels_placeholder(n, device),
                  contiguous(geometry.camera_from_world), geometry.intrinsics,
                  _full_background(None, 1, device), geometry.width, geometry.height, geometry.near, geometry.far)
    seen, radii_px = Rasterization(scene, visibility_only=True).forward_visibility()
    cameras = (num_cameras,) if geometry.batched else ()
    return VisibilityOutput(visibility=seen.view(*cameras, n), radii_px=radii_px.view(*cameras, n))
