"""Fused steps of the SLAM loops: the tracking and mapping losses with their gradients, and the pose matrix.

A tracking iteration at 1200 x 680 is a few milliseconds of GPU work, and each small torch operation
costs the host several microseconds: the tracking loss written as torch ops is ~35 of them forward and
backward, the mapping loss ~100. Here each is a few Warp kernels per call, launched through wsplat.launcher.
`neds_slam.slam.losses` stays the reference that the tests hold these to. The map's per-row Adam step, fused
the same way, is `neds_slam.slam.map.adam`.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
import warp as wp

from neds_slam.evaluation.image import SSIM_K1, SSIM_K2, SSIM_SIGMA_PX, SSIM_WINDOW_PX, ssim_window
from neds_slam.kernels import mapping_loss as mk
from neds_slam.kernels import pose as pk
from neds_slam.kernels.tracking_loss import tracking_loss_tiles
from wsplat import launcher

LOSS_BLOCK = 256
"""Pixels per block of the loss kernel on CUDA (each block adds its sum to the loss with one atomic)."""


def _loss_block(device: torch.device) -> int:
    """Threads per block of the loss kernels: LOSS_BLOCK on CUDA, one on the CPU, unless Warp emulates CUDA
    blocks there (wp.config.enable_cpu_blocks), which lets the CPU tests run the CUDA block path."""
    emulated = getattr(wp.config, "enable_cpu_blocks", False)  # Warp >= 1.18 only
    return LOSS_BLOCK if device.type == "cuda" or emulated else 1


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
        block = _loss_block(device)
        view = launcher.array_view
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
    """`neds_slam.slam.losses.tracking_loss` in one kernel: the same value and gradients (shapes as there:
    [H, W, 3] colours, [H, W] depths and silhouette, all float32 on one device). The silhouette gets a
    gradient only with `normalise_depth` (the mask itself carries none)."""
    for name, t, shape in (("rendered_color", rendered_color, (*depth.shape, 3)), ("rendered_depth", rendered_depth, depth.shape),
                           ("rendered_alpha", rendered_alpha, depth.shape), ("color", color, (*depth.shape, 3))):
        if tuple(t.shape) != tuple(shape) or t.dtype != torch.float32 or t.device != depth.device:
            raise ValueError(f"{name}: expected float32 {list(shape)} on {depth.device}, got {t.dtype} {list(t.shape)} on {t.device}")
    return _TrackingLoss.apply(rendered_color.contiguous(), rendered_depth.contiguous(), rendered_alpha.contiguous(),
                               color.contiguous(), depth.contiguous(), silhouette_threshold, color_weight, depth_weight,
                               bool(normalise_depth))


class _PoseMatrix(torch.autograd.Function):
    """camera_from_world [4, 4] from (wxyz quaternion [4], translation [3]): one launch each way."""

    @staticmethod
    def forward(ctx, quat, translation):
        device = quat.device
        pose = torch.empty(4, 4, dtype=torch.float32, device=device)
        view = launcher.array_view
        launcher.launch(pk.pose_from_quat_translation_kernel, (1,),
                        [view(quat.view(1, 4), wp.vec4), view(translation.view(1, 3), wp.vec3)],
                        [view(pose.view(1, 4, 4), wp.mat44)], launcher.warp_device(device))
        ctx.save_for_backward(quat)
        return pose

    @staticmethod
    def backward(ctx, adj_pose):
        (quat,) = ctx.saved_tensors
        device = quat.device
        adj_quat = torch.empty(4, dtype=torch.float32, device=device)
        adj_translation = torch.empty(3, dtype=torch.float32, device=device)
        view = launcher.array_view
        launcher.launch(pk.pose_from_quat_translation_backward, (1,),
                        [view(quat.view(1, 4), wp.vec4), view(adj_pose.contiguous().view(1, 4, 4), wp.mat44)],
                        [view(adj_quat.view(1, 4), wp.vec4), view(adj_translation.view(1, 3), wp.vec3)],
                        launcher.warp_device(device))
        return adj_quat, adj_translation


def pose_matrix(quat_wxyz: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """`poses.pose_from_quat_translation` for one pose (quaternion [4] wxyz, any non-zero norm;
    translation [3] in metres; float32), differentiable in both: one kernel forward, one backward."""
    if tuple(quat_wxyz.shape) != (4,) or tuple(translation.shape) != (3,):
        raise ValueError(f"quat_wxyz [4] and translation [3] expected, got {list(quat_wxyz.shape)} and {list(translation.shape)}")
    if quat_wxyz.dtype != torch.float32 or translation.dtype != torch.float32:
        raise ValueError(f"quat_wxyz and translation must be float32, got {quat_wxyz.dtype} and {translation.dtype}")
    return _PoseMatrix.apply(quat_wxyz.contiguous(), translation.contiguous())


def keep_best_pose(loss: torch.Tensor, quat_wxyz: torch.Tensor, translation: torch.Tensor, best_loss: torch.Tensor,
                   best_quat: torch.Tensor, best_translation: torch.Tensor) -> None:
    """In place: best_* = (loss, quat, translation) when loss (0-d) is finite and below best_loss (0-d);
    all float32 on one device, read and written there (no host read)."""
    view = launcher.array_view
    launcher.launch(pk.keep_best_pose, (1,),
                    [view(loss.detach().reshape(1)), view(quat_wxyz.detach().view(1, 4), wp.vec4),
                     view(translation.detach().view(1, 3), wp.vec3)],
                    [view(best_loss.view(1)), view(best_quat.view(1, 4), wp.vec4),
                     view(best_translation.view(1, 3), wp.vec3)],
                    launcher.warp_device(loss.device))


def _blur_valid(planes: torch.Tensor, window: torch.Tensor) -> torch.Tensor:
    """[P, H, W] -> [P, H - k + 1, W - k + 1]: the separable valid-mode window, plane by plane."""
    p, k = planes.shape[0], window.numel()
    x = F.conv2d(planes.unsqueeze(0), window.view(1, 1, 1, k).expand(p, 1, 1, k), groups=p)
    return F.conv2d(x, window.view(1, 1, k, 1).expand(p, 1, k, 1), groups=p).squeeze(0)


def _blur_valid_adjoint(planes: torch.Tensor, window: torch.Tensor) -> torch.Tensor:
    """The adjoint of _blur_valid: [P, H', W'] -> [P, H' + k - 1, W' + k - 1] (transposed convolutions)."""
    p, k = planes.shape[0], window.numel()
    x = F.conv_transpose2d(planes.unsqueeze(0), window.view(1, 1, k, 1).expand(p, 1, k, 1), groups=p)
    return F.conv_transpose2d(x, window.view(1, 1, 1, k).expand(p, 1, 1, k), groups=p).squeeze(0)


class _MappingLoss(torch.autograd.Function):
    """The mapping loss; forward keeps the SSIM partials, backward blurs them back and adds the L1 signs."""

    @staticmethod
    def forward(ctx, rendered_color, rendered_depth, color, depth, color_weight, depth_weight, l1_weight):
        device = rendered_depth.device
        height, width = rendered_depth.shape
        window = ssim_window(SSIM_WINDOW_PX, SSIM_SIGMA_PX, torch.float32, device)
        wp_device = launcher.warp_device(device)
        view = launcher.array_view
        planes = torch.empty(mk.NUM_STAT_PLANES, height, width, dtype=torch.float32, device=device)
        sums = torch.zeros(mk.NUM_SUMS, dtype=torch.float32, device=device)
        loss = torch.empty(1, dtype=torch.float32, device=device)
        block = _loss_block(device)
        num_pixels = height * width
        out_h, out_w = height - SSIM_WINDOW_PX + 1, width - SSIM_WINDOW_PX + 1
        partials = torch.zeros(mk.NUM_PARTIAL_PLANES, out_h, out_w, dtype=torch.float32, device=device)
        constants = (float(3 * num_pixels), float(3 * out_h * out_w), float(color_weight), float(depth_weight),
                     float(l1_weight))
        launcher.launch(mk.stack_ssim_inputs, (height, width),
                        [view(rendered_color, wp.vec3), view(color, wp.vec3)], [view(planes)], wp_device)
        stats = _blur_valid(planes, window).contiguous()
        launcher.launch(mk.mapping_loss_terms, ((num_pixels + block - 1) // block,),
                        [view(rendered_color.view(-1, 3), wp.vec3), view(rendered_depth.view(-1)),
                         view(color.view(-1, 3), wp.vec3), view(depth.view(-1)), view(stats), width, height,
                         SSIM_K1 ** 2, SSIM_K2 ** 2],  # C1, C2 for images in [0, 1]
                        [view(sums), view(partials)], wp_device, block_dim=block, tiled=True)
        launcher.launch(mk.mapping_loss_total, (1,), [view(sums), *constants], [view(loss)], wp_device)
        ctx.constants = constants
        ctx.save_for_backward(rendered_color, rendered_depth, color, depth, partials, sums)
        return loss.view(())

    @staticmethod
    def backward(ctx, grad_loss):
        rendered_color, rendered_depth, color, depth, partials, sums = ctx.saved_tensors
        device = rendered_depth.device
        height, width = rendered_depth.shape
        window = ssim_window(SSIM_WINDOW_PX, SSIM_SIGMA_PX, torch.float32, device)
        blurred = _blur_valid_adjoint(partials, window).contiguous()
        adj_color = torch.empty_like(rendered_color)
        adj_depth = torch.empty_like(rendered_depth)
        view = launcher.array_view
        launcher.launch(mk.mapping_loss_backward, (height, width),
                        [view(grad_loss.reshape(1).contiguous()), view(sums), view(rendered_color, wp.vec3),
                         view(rendered_depth), view(color, wp.vec3), view(depth), view(blurred), *ctx.constants],
                        [view(adj_color, wp.vec3), view(adj_depth)], launcher.warp_device(device))
        return adj_color, adj_depth, None, None, None, None, None


def fused_mapping_loss(rendered_color: torch.Tensor, rendered_depth: torch.Tensor, color: torch.Tensor,
                       depth: torch.Tensor, *, color_weight: float, depth_weight: float, l1_weight: float) -> torch.Tensor:
    """`neds_slam.slam.losses.mapping_loss` in five kernels and four convolutions (forward and backward together)
    instead of ~100 small operations: the same value and gradients. Shapes: colours [H, W, 3], depths
    [H, W] (metres, 0 = no measurement), float32 on one device, H and W at least the SSIM window (`SSIM_WINDOW_PX`)."""
    height, width = depth.shape
    for name, t, shape in (("rendered_color", rendered_color, (height, width, 3)), ("rendered_depth", rendered_depth, (height, width)),
                           ("color", color, (height, width, 3))):
        if tuple(t.shape) != shape or t.dtype != torch.float32 or t.device != depth.device:
            raise ValueError(f"{name}: expected float32 {list(shape)} on {depth.device}, got {t.dtype} {list(t.shape)} on {t.device}")
    if min(height, width) < SSIM_WINDOW_PX:
        raise ValueError(f"depth: images of {width}x{height} are smaller than the {SSIM_WINDOW_PX}-pixel SSIM window")
    return _MappingLoss.apply(rendered_color.contiguous(), rendered_depth.contiguous(), color.contiguous(),
                              depth.contiguous(), color_weight, depth_weight, l1_weight)
