"""The torch.autograd.Function over one Rasterization: forward launches, and a backward that launches the
renderer's hand-written adjoint kernels (Rasterization.backward; no Warp autodiff, no wp.Tape); and the
forward alone, outside autograd, for renders no gradient is asked of."""

from __future__ import annotations

import threading

import torch

from .launcher import stream_key
from .rasterize import Rasterization
from .scene import Images, Scene


_ZERO_CACHE_SIZE = 8
_zero_gradients: dict[tuple, torch.Tensor] = {}
_zeros_lock = threading.Lock()


def _zeros_if_none(gradient: torch.Tensor | None, output: torch.Tensor) -> torch.Tensor:
    """`gradient`, or for an output the loss did not use a zero one of its shape: made once per shape,
    dtype, device and CUDA stream and shared, since the backward kernels only read image gradients."""
    if gradient is not None:
        return gradient
    key = (output.shape, output.dtype, output.device, stream_key(output.device))
    zeros = _zero_gradients.get(key)
    if zeros is None:
        zeros = torch.zeros_like(output)
        with _zeros_lock:  # two threads may render at once
            if len(_zero_gradients) >= _ZERO_CACHE_SIZE:
                _zero_gradients.pop(next(iter(_zero_gradients)))
            _zero_gradients[key] = zeros
    return zeros


class RenderFunction(torch.autograd.Function):
    """Differentiable rasterisation: inputs are a Scene's tensors, outputs the flattened Images."""

    @staticmethod
    def forward(ctx, means, radii, scales, quats, opacities, channels, camera_from_world, intrinsics, background,
                width, height, near, far):
        scene = Scene(means, radii, scales, quats, opacities, channels, camera_from_world, intrinsics, background,
                      width, height, near, far)
        raster = Rasterization(scene)
        images: Images = raster.forward()
        ctx.raster = raster
        # An output the loss does not use gets None, not a zero-filled gradient: visibility and radii_px
        # never have one, and alpha often not (a fill and an allocation each per backward, at 3M Gaussians
        # 24 MB of them for the two per-Gaussian outputs).
        ctx.set_materialize_grads(False)
        # Saved so that autograd reports an in-place change of an input before backward.
        ctx.save_for_backward(means, radii, scales, quats, opacities, channels, camera_from_world)
        ctx.mark_non_differentiable(images.visibility, images.radii_px)
        return images.channels, images.depth, images.alpha, images.visibility, images.radii_px

    @staticmethod
    def backward(ctx, adj_channels, adj_depth, adj_alpha, _adj_visibility, _adj_radii_px):
        raster: Rasterization | None = ctx.raster
        if raster is None:
            raise RuntimeError("wsplat.render: backward called twice on one render; render again instead")
        ctx.raster = None  # frees this render's buffers once the gradients are out
        ctx.saved_tensors  # noqa: B018 -- raises if an input was modified in place since forward
        needs = ctx.needs_input_grad
        geometry = any(needs[i] for i in (0, 1, 2, 3))  # means, radii, scales, quats
        appearance = needs[4] or needs[5]  # opacities, channels (colours and features)
        images = raster.images
        adj_channels = _zeros_if_none(adj_channels, images.channels)
        adj_depth = _zeros_if_none(adj_depth, images.depth)
        adj_alpha = _zeros_if_none(adj_alpha, images.alpha)
        g = raster.backward(adj_channels, adj_depth, adj_alpha, geometry=geometry, camera=needs[6],
                            appearance=appearance)
        return (g.means, g.radii, g.scales, g.quats, g.opacities, g.channels, g.camera_from_world,
                None, None, None, None, None, None)


def render_without_grad(means, radii, scales, quats, opacities, channels, camera_from_world, intrinsics, background,
                        width, height, near, far) -> tuple[torch.Tensor, ...]:
    """RenderFunction's forward outside autograd, for a render of which no gradient can be asked (grad mode
    off, or no input requiring one): no autograd node, no inputs saved; nothing of the render is
    kept once its images are returned. Same arguments and outputs as RenderFunction.apply."""
    scene = Scene(means, radii, scales, quats, opacities, channels, camera_from_world, intrinsics, background,
                  width, height, near, far)
    images: Images = Rasterization(scene, for_backward=False).forward()
    return images.channels, images.depth, images.alpha, images.visibility, images.radii_px
