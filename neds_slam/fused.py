"""Fused steps of the SLAM loops: the tracking loss with its gradient, and the map's per-row Adam.

A tracking iteration at 1200 x 680 is a few milliseconds of GPU work, and each small torch operation
costs the host several microseconds: the loss written as torch ops is ~35 of them forward and backward,
the map's Adam step ~50. Here each is a Warp kernel per call (per trainable quantity for Adam), launched
through wsplat.launcher. `neds_slam.losses.tracking_loss` and `GaussianMap.adam_step`'s torch form stay the
reference that the tests hold these to.
"""

from __future__ import annotations

import torch
import warp as wp

from neds_slam.kernels.adam import adam_rows
from neds_slam.kernels.tracking_loss import tracking_loss_tiles
from wsplat import launcher

LOSS_BLOCK = 256
"""Pixels per block of the loss kernel on CUDA (each block adds its sum to the loss with one atomic)."""


class _TrackingLoss(torch.autograd.Function):
    """Eq. 10's masked L1 sum; forward writes the per-pixel gradient, backward scales it."""

    @staticmethod
    def forward(ctx, rendered_color, rendered_depth, rendered_alpha, color, depth, silhouette_threshold,
                color_weight, depth_weight, normalise_depth):
        device = rendered_depth.device
        num_pixels = rendered_depth.numel()
        loss = torch.zeros(1, dtype=torch.float32, device=device)
        adj_color = torch.empty_like(rendered_color)
        adj_depth = torch.empty_like(rendered_depth)
        adj_alpha = torch.empty_like(rendered_alpha)
        cuda = device.type == "cuda"
        block = LOSS_BLOCK if cuda else 1
        view = launcher.array_view
        with launcher.warp_on_torch_stream(device):
            launcher.launch(
                tracking_loss_tiles, ((num_pixels + block - 1) // block,),
                [view(rendered_color.view(-1, 3), wp.vec3), view(rendered_depth.view(-1)), view(rendered_alpha.view(-1)),
                 view(color.view(-1, 3), wp.vec3), view(depth.view(-1)), num_pixels, float(silhouette_threshold), float(color_weight), float(depth_weight),
                 int(normalise_depth)],
                [view(loss), view(adj_color.view(-1, 3), wp.vec3), view(adj_depth.view(-1)), view(adj_alpha.view(-1))],
                launcher.warp_device(device), block_dim=block, tiled=True)
        ctx.save_for_backward(adj_color, adj_depth, adj_alpha if normalise_depth else None)
        return loss.view(())

    @staticmethod
    def backward(ctx, grad_loss):
        adj_color, adj_depth, adj_alpha = ctx.saved_tensors
        return (adj_color * grad_loss, adj_depth * grad_loss, None if adj_alpha is None else adj_alpha * grad_loss,
                None, None, None, None, None, None)


def fused_tracking_loss(rendered_color: torch.Tensor, rendered_depth: torch.Tensor, rendered_alpha: torch.Tensor,
                        color: torch.Tensor, depth: torch.Tensor, *, silhouette_threshold: float, color_weight: float,
                        depth_weight: float, normalise_depth: bool = False) -> torch.Tensor:
    """`neds_slam.losses.tracking_loss` in one kernel: the same value and gradients (shapes as there:
    [H, W, 3] colours, [H, W] depths and silhouette, all float32 on one device). The silhouette gets a
    gradient only with `normalise_depth` (the mask itself carries none)."""
    for name, t, shape in (("rendered_color", rendered_color, (*depth.shape, 3)), ("rendered_depth", rendered_depth, depth.shape),
                           ("rendered_alpha", rendered_alpha, depth.shape), ("color", color, (*depth.shape, 3))):
        if tuple(t.shape) != tuple(shape) or t.dtype != torch.float32 or t.device != depth.device:
            raise ValueError(f"{name}: expected float32 {list(shape)} on {depth.device}, got {t.dtype} {list(t.shape)} on {t.device}")
    return _TrackingLoss.apply(rendered_color.contiguous(), rendered_depth.contiguous(), rendered_alpha.contiguous(),
                               color.contiguous(), depth.contiguous(), silhouette_threshold, color_weight, depth_weight,
                               bool(normalise_depth))


def _rows(t: torch.Tensor) -> torch.Tensor:
    """[N] or [N, W] as [N, W]."""
    return t.view(t.shape[0], -1)


def adam_rows_step(param: torch.Tensor, exp_avg: torch.Tensor, exp_avg_sq: torch.Tensor, step: torch.Tensor,
                   grad: torch.Tensor, *, lr: float, betas: tuple[float, float], eps: float,
                   clamp: tuple[float, float] | None = None) -> None:
    """One Adam step in place on `param` [N, ...] and its moments (same shape), with per-row counts
    step [N] (float, the count before this step; not changed here: add 1 once every quantity is done).
    Optionally clamps the result to clamp = (lo, hi). All contiguous float32 on one device."""
    for name, t in (("param", param), ("exp_avg", exp_avg), ("exp_avg_sq", exp_avg_sq), ("grad", grad)):
        if t.shape != param.shape or t.dtype != torch.float32 or not t.is_contiguous():
            raise ValueError(f"{name}: expected contiguous float32 {list(param.shape)}, got {t.dtype} {list(t.shape)}")
    if step.shape != param.shape[:1]:
        raise ValueError(f"step: expected shape [{param.shape[0]}], got {list(step.shape)}")
    lo, hi = clamp if clamp is not None else (0.0, 0.0)
    view = launcher.array_view
    with launcher.warp_on_torch_stream(param.device):
        launcher.launch(
            adam_rows, (param.shape[0], _rows(param).shape[1]),
            [view(_rows(grad)), view(step), float(lr), float(betas[0]), float(betas[1]), float(eps),
             int(clamp is not None), float(lo), float(hi)],
            [view(_rows(param)), view(_rows(exp_avg)), view(_rows(exp_avg_sq))],
            launcher.warp_device(param.device))
