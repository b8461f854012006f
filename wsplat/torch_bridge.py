"""The torch.autograd.Function over one Rasterization: forward launches, backward through its wp.Tape."""

from __future__ import annotations

import torch

from .launcher import warp_on_torch_stream
from .rasterize import Images, Rasterization, Scene


class RenderFunction(torch.autograd.Function):
    """Differentiable rasterisation: inputs are a Scene's tensors, outputs the flattened Images."""

    @staticmethod
    def forward(ctx, means, radii, scales, quats, opacities, channels, camera_from_world, intrinsics, background,
                width, height, near, far):
        scene = Scene(means, radii, scales, quats, opacities, channels, camera_from_world, intrinsics, background,
                      width, height, near, far)
        raster = Rasterization(scene)
        with warp_on_torch_stream(means.device):
            images: Images = raster.forward()
        ctx.raster = raster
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
        with warp_on_torch_stream(adj_channels.device):
            g = raster.backward(adj_channels, adj_depth, adj_alpha, geometry=geometry, camera=needs[6],
                                appearance=appearance)
        return (g.means, g.radii, g.scales, g.quats, g.opacities, g.channels, g.camera_from_world,
                None, None, None, None, None, None)
