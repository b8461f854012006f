"""Tracking: one frame's camera pose optimised against the fixed map (the map receives no gradient).

The pose is a unit quaternion (wxyz, optimised unnormalised and normalised in the forward) and a
translation of camera_from_world, optimised with Adam from an initial guess (the motion model's). The loss
is the paper's Eq. 10; the lowest-loss pose seen is kept on the device (no host reads inside the loop).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch

import wsplat
from neds_slam.configs import ConfigError, TrackingConfig
from neds_slam.slam.map.gaussian_map import RenderTensors
from neds_slam.slam.fused import fused_tracking_loss, keep_best_pose, pose_matrix
from neds_slam.slam.front_end.icp import DepthLevel, depth_pyramid, icp_pose, rendered_depth
from neds_slam.slam.losses import depth_noise_weights
from neds_slam.common.poses import (camera_distance_m, pose_from_quat_translation, quat_translation_from_pose,
                             rotation_angle_deg)
from neds_slam.slam.front_end.pyramid import coarse_frame


@dataclass(frozen=True)
class TrackingResult:
    """The outcome of tracking one frame.

    Attributes:
        camera_from_world: [4, 4] the accepted pose (the motion-model pose when tracking diverged).
        loss: the best loss reached (a Python float; NaN when every iteration was non-finite).
        iterations: optimisation iterations run, at both levels (coarse_iterations of them on the coarse frame).
        diverged: whether the optimised pose was rejected.
        reason: why it was rejected, or None.
        loss_history: losses read back every `log_every` iterations (empty when log_every == 0).
        recovered_from: why the first attempt was rejected when the recovery's pose was accepted, else None.
        coarse_iterations: how many of `iterations` ran on the coarse frame.
        icp_accepted: whether geometric tracking's pose started the accepted attempt's photometric
            refinement (None when ICP is off).
        icp_inlier_fraction: the fraction of the frame's pixels ICP matched in that attempt (None when off).
    """

    camera_from_world: torch.Tensor
    loss: float
    iterations: int
    diverged: bool = False
    reason: str | None = None
    loss_history: tuple[float, ...] = ()
    recovered_from: str | None = None
    coarse_iterations: int = 0
    icp_accepted: bool | None = None
    icp_inlier_fraction: float | None = None


@dataclass(frozen=True)
class _Geometry:
    """The depth pyramids ICP aligns: the frame's, and the map's rendered at `reference_camera_from_world`."""

    source: list[DepthLevel]
    reference: list[DepthLevel]
    reference_camera_from_world: torch.Tensor


def check_frame_size(config: TrackingConfig, width: int, height: int) -> None:
    """Before a run: the pyramids the tracking settings ask for fit frames of width x height pixels.

    Raises:
        ConfigError: naming `tracking.icp.levels` or `tracking.coarse_factor` when a level would be
            smaller than one pixel.
    """
    side = min(width, height)
    if config.icp.levels > 0 and 2 ** (config.icp.levels - 1) > side:
        fitting = side.bit_length()  # the most levels whose coarsest factor 2^(L-1) <= side
        raise ConfigError(f"tracking.icp.levels: {config.icp.levels} levels halve the {width} x {height} frames "
                          f"below one pixel; at most {fitting} fit")
    if config.coarse_iterations > 0 and config.coarse_factor > side:
        raise ConfigError(f"tracking.coarse_factor: {config.coarse_factor} is larger than the {width} x {height} "
                          "frames")


def track_frame(gaussians: RenderTensors, color: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
                initial_camera_from_world: torch.Tensor, config: TrackingConfig, *,
                recovery_camera_from_world: torch.Tensor | None = None, limit_scale: float = 1.0) -> TrackingResult:
    """Optimise camera_from_world for one RGB-D frame against the (fixed) map.

    Args:
        gaussians: the map, detached (see `GaussianMap.render_tensors()`).
        color: [H, W, 3] measured RGB in [0, 1].
        depth: [H, W] measured depth in metres (0 = invalid).
        K: [3, 3] pinhole intrinsics in pixels.
        initial_camera_from_world: [4, 4] initial guess (the motion-model prediction), world -> camera.
        config: the tracking settings.
        recovery_camera_from_world: [4, 4] where a second attempt starts when the first diverges (the
            previous frame's pose: a camera that stopped or turned back leaves the constant-velocity guess
            behind), run for `config.recovery_iterations`; None (or 0 iterations) for no second attempt.
        limit_scale: multiplies the divergence limits (the run's frame stride: the limits are per frame
            of the sequence, and every 4th frame moves about 4 times as far).

    Returns:
        The accepted pose and diagnostics; divergence (non-finite loss, or a pose further from its attempt's
        start than the config allows) that the recovery does not fix falls back to the initial guess. With
        `config.icp.levels > 0` each attempt starts its photometric iterations from ICP's pose when ICP
        accepts it (`neds_slam.slam.front_end.icp`), and is judged against its own start all the same.
    """
    _check_frame(color, depth, K, initial_camera_from_world)
    coarse = coarse_frame(color, depth, K, config.coarse_factor) if config.coarse_iterations > 0 else None
    initial = initial_camera_from_world.detach()
    geometry = _geometry(gaussians, depth, K, initial, config) if config.icp.levels > 0 else None
    first = _attempt(gaussians, color, depth, K, coarse, initial, config, config.iterations, limit_scale, geometry)
    if not first.diverged or recovery_camera_from_world is None or config.recovery_iterations == 0:
        return first
    restart = recovery_camera_from_world.detach()
    second = _attempt(gaussians, color, depth, K, coarse, restart, config, config.recovery_iterations, limit_scale,
                      geometry)
    iterations = first.iterations + second.iterations
    coarse_iterations = first.coarse_iterations + second.coarse_iterations
    if second.diverged:
        return replace(first, iterations=iterations, coarse_iterations=coarse_iterations,
                       reason=f"{first.reason}; the recovery too: {second.reason}")
    return replace(second, iterations=iterations, coarse_iterations=coarse_iterations, recovered_from=first.reason)


def _geometry(gaussians: RenderTensors, depth: torch.Tensor, K: torch.Tensor, reference_camera_from_world: torch.Tensor,
              config: TrackingConfig) -> _Geometry:
    """The frame's depth pyramid and the map's, rendered once at the reference pose (the tracking's start)."""
    height, width = depth.shape
    settings = config.icp
    reference_depth = rendered_depth(gaussians, reference_camera_from_world, K, width, height, settings.alpha_threshold)
    return _Geometry(depth_pyramid(depth, K, settings.levels, settings.edge_fraction),
                     depth_pyramid(reference_depth, K, settings.levels, settings.edge_fraction),
                     reference_camera_from_world)


def _attempt(gaussians: RenderTensors, color: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
             coarse: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None, initial: torch.Tensor,
             config: TrackingConfig, iterations: int, limit_scale: float,
             geometry: _Geometry | None = None) -> TrackingResult:
    """One tracking attempt from `initial`: ICP from it (when `geometry` is given, its pose kept when
    accepted), then coarse_iterations on the coarse frame (when `coarse` is given) from that start, then
    `iterations` at full resolution from the coarse level's best pose, judged against `initial`."""
    start, coarse_loss, coarse_taken = initial, float("inf"), 0
    history: tuple[float, ...] = ()
    icp_accepted = icp_fraction = None
    if geometry is not None:
        found = icp_pose(geometry.source, geometry.reference, geometry.reference_camera_from_world, initial, config.icp)
        icp_accepted, icp_fraction = found.accepted, found.inlier_fraction
        if found.accepted:
            # ICP can slide along surfaces the geometry leaves free (a wall, a floor) where the image
            # does not: its pose stands only where the photometric loss agrees it is the better start.
            icp_accepted = _start_loss(gaussians, color, depth, K, found.camera_from_world, config) < \
                _start_loss(gaussians, color, depth, K, initial, config)
        if icp_accepted:
            start = found.camera_from_world
    if coarse is not None:
        # A fresh optimiser at the full resolution: the coarse loss sums 1 / factor^2 as many pixels, and
        # Adam's moments of that loss would size the first full-resolution steps wrongly.
        start, coarse_loss, history, coarse_taken = _optimise_pose(gaussians, *coarse, start, config,
                                                                   config.coarse_iterations)
    pose, loss, fine_history, taken = _optimise_pose(gaussians, color, depth, K, start, config, iterations)
    if taken == 0 and coarse_taken > 0:
        # No full-resolution iteration ran: the coarse pose stands, with the loss at its own level.
        pose, loss = start, coarse_loss
    if taken == 0 and coarse_taken == 0 and icp_accepted:
        pose = start  # ICP alone: its pose is the result (the loss stays unknown, NaN)
    result = _accept(pose, initial, loss, config, history + fine_history, coarse_taken + taken, limit_scale,
                     geometric=bool(icp_accepted))
    return replace(result, coarse_iterations=coarse_taken, icp_accepted=icp_accepted, icp_inlier_fraction=icp_fraction)


def _start_loss(gaussians: RenderTensors, color: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
                camera_from_world: torch.Tensor, config: TrackingConfig) -> float:
    """The tracking loss at camera_from_world [4, 4] per pixel of its mask (comparable between poses
    that see different amounts of the map), without gradient; inf when no pixel is in the mask."""
    height, width = depth.shape
    with torch.no_grad():
        out = wsplat.render(gaussians.means, gaussians.opacities, gaussians.colors, camera_from_world, K, width, height,
                            radii=gaussians.radii)
        weights = depth_noise_weights(depth) if config.depth_noise_weighting else None
        target_depth = depth if weights is None else depth * weights
        loss = _render_loss(out, out.color, color, target_depth, weights, config)
        mask = (depth > 0) & (out.alpha > config.silhouette_threshold)
        loss, pixels = torch.stack([loss, mask.sum(dtype=torch.float32)]).tolist()  # the one host read
    return loss / pixels if pixels > 0 else float("inf")


def _render_loss(out: wsplat.RenderOutput, rendered_color: torch.Tensor, color: torch.Tensor,
                 target_depth: torch.Tensor, weights: torch.Tensor | None, config: TrackingConfig) -> torch.Tensor:
    """Eq. 10's tracking loss (fused) of a render against the frame: rendered_color [H, W, 3] (the render's
    colour, after any exposure), target_depth [H, W] already multiplied by `weights` when given."""
    rendered_depth = out.depth if weights is None else out.depth * weights
    return fused_tracking_loss(rendered_color, rendered_depth, out.alpha, color, target_depth,
                               silhouette_threshold=config.silhouette_threshold, color_weight=config.color_weight,
                               depth_weight=config.depth_weight, normalise_depth=config.normalise_depth)


def _optimise_pose(gaussians: RenderTensors, color: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
                   initial: torch.Tensor, config: TrackingConfig,
                   iterations: int) -> tuple[torch.Tensor, float, tuple[float, ...], int]:
    """Up to `iterations` Adam steps on the pose from `initial` (fewer when it converges first, see
    `converged`): (the lowest-loss pose [4, 4], its loss, the logged losses, the steps taken)."""
    height, width = depth.shape
    # In the camera's own frame, the pose is an increment on the start (camera_from_world = increment @ start,
    # the increment starting at the identity): a rotation step then turns the camera about its own centre.
    # In the world frame a rotation step turns it about the world origin, which moves the camera by the
    # step times its distance from the origin, coupling rotation and translation (a real sequence's origin
    # is often metres away).
    local = config.camera_frame_steps
    start = initial
    if local:
        initial = torch.eye(4, dtype=start.dtype, device=start.device)
    quat0, trans0 = (t.contiguous() for t in quat_translation_from_pose(initial))
    quat = quat0.clone().requires_grad_(True)
    trans = trans0.clone().requires_grad_(True)
    # Fused on CUDA: one kernel per step instead of a dozen, which matters at ~5 ms per iteration.
    groups = [{"params": [quat], "lr": config.lr_rotation}, {"params": [trans], "lr": config.lr_translation}]
    exposure = None
    if config.exposure_compensation:
        # (log gain, offset) of the render's colours for this frame only: a real camera's auto-exposure
        # changes the frame's brightness, which the pose must not be moved to explain.
        exposure = torch.zeros(2, dtype=depth.dtype, device=depth.device, requires_grad=True)
        groups.append({"params": [exposure], "lr": config.lr_exposure})
    optimizer = torch.optim.Adam(groups, fused=quat.device.type == "cuda")
    decay = config.lr_final_fraction ** (1.0 / max(iterations - 1, 1))
    # A constant rate needs no scheduler: its Python step costs about as much host time as Adam's.
    schedule = torch.optim.lr_scheduler.ExponentialLR(optimizer, gamma=decay) if decay != 1.0 else None
    best_loss = torch.full((), float("inf"), dtype=depth.dtype, device=depth.device)
    best_quat, best_trans = quat0.clone(), trans0.clone()
    history: list[float] = []
    # |w D_render - w D| = w |D_render - D| for w > 0: the weights ride on both depths, so the fused loss
    # needs no per-pixel weight input (and the mask, depth > 0, is unchanged).
    weights = depth_noise_weights(depth) if config.depth_noise_weighting else None
    target_depth = depth if weights is None else depth * weights
    window = config.converge_window
    window_start = (quat.detach().clone(), trans.detach().clone()) if window else None
    taken = 0
    for iteration in range(iterations):
        camera_from_world = pose_matrix(quat, trans)
        if local:
            camera_from_world = camera_from_world @ start
        out = wsplat.render(gaussians.means, gaussians.opacities, gaussians.colors, camera_from_world, K, width, height,
                            radii=gaussians.radii)
        rendered_color = out.color if exposure is None else out.color * exposure[0].exp() + exposure[1]
        loss = _render_loss(out, rendered_color, color, target_depth, weights, config)
        if config.normalise_loss:
            loss = loss / masked_pixels(out.alpha, depth, config.silhouette_threshold)
        keep_best_pose(loss, quat, trans, best_loss, best_quat, best_trans)
        if config.log_every and iteration % config.log_every == 0:
            history.append(float(loss.detach()))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        if schedule is not None:
            schedule.step()
        taken = iteration + 1
        if window and taken % window == 0 and taken < iterations:
            if converged(window_start, quat, trans, config):
                break
            window_start = (quat.detach().clone(), trans.detach().clone())
    with torch.no_grad():
        best_pose = pose_from_quat_translation(best_quat, best_trans)
        if local:
            best_pose = best_pose @ start
    return best_pose, float(best_loss), tuple(history), taken


def converged(window_start: tuple[torch.Tensor, torch.Tensor], quat: torch.Tensor, trans: torch.Tensor,
              config: TrackingConfig) -> bool:
    """Whether, since `window_start`, the pose (quaternion, translation as optimised) moved less than
    converge_fraction of converge_window steps (window x lr_translation metres, window x 2 lr_rotation
    radians): one host read of two numbers."""
    start_quat, start_trans = window_start
    with torch.no_grad():
        moved = torch.linalg.vector_norm(trans - start_trans)
        a = torch.nn.functional.normalize(quat, dim=0)
        b = torch.nn.functional.normalize(start_quat, dim=0)
        b = b * torch.where((a * b).sum() < 0, -1.0, 1.0)  # q and -q are the same rotation
        # The rotation angle from the chord between the unit quaternions: 4 asin(|a - b| / 2), exact in
        # float32 for small angles (2 acos(a . b) loses them below ~0.04 degrees).
        turned = 4.0 * torch.asin((torch.linalg.vector_norm(a - b) / 2.0).clamp(max=1.0))
        moved_m, turned_rad = torch.stack([moved, turned]).tolist()  # the one host read
    steps = config.converge_window * config.converge_fraction
    return moved_m < steps * config.lr_translation and turned_rad < steps * 2.0 * config.lr_rotation


def masked_pixels(rendered_alpha: torch.Tensor, depth: torch.Tensor, silhouette_threshold: float) -> torch.Tensor:
    """The number of pixels in the tracking loss's mask (valid depth, silhouette above the threshold), as a
    0-d float tensor of at least 1, without gradient and without a host read."""
    mask = (depth > 0) & (rendered_alpha.detach() > silhouette_threshold)
    return mask.sum(dtype=torch.float32).clamp_min(1.0)


def _accept(pose: torch.Tensor, initial: torch.Tensor, loss: float, config: TrackingConfig,
            history: tuple[float, ...], iterations: int, limit_scale: float, *, geometric: bool = False) -> TrackingResult:
    """Reject a non-finite or implausibly far pose, falling back to the initial guess. `geometric`: the pose
    came from an accepted ICP, so with no photometric iteration it stands (judged by the same limits)."""
    if iterations == 0 and not geometric:
        return TrackingResult(initial.clone(), loss if loss != float("inf") else float("nan"), 0, loss_history=history)
    if iterations == 0:
        loss = float("nan")  # ICP's pose alone: no photometric loss was evaluated
    elif not loss < float("inf"):
        return TrackingResult(initial.clone(), float("nan"), iterations, True, "non-finite tracking loss", history)
    if not bool(torch.isfinite(pose).all()):
        return TrackingResult(initial.clone(), float("nan"), iterations, True, "non-finite pose", history)
    jump_m = float(camera_distance_m(pose, initial))
    turn_deg = float(rotation_angle_deg(pose, initial))
    limit_m = config.divergence_translation_m * limit_scale
    limit_deg = config.divergence_rotation_deg * limit_scale
    if jump_m > limit_m or turn_deg > limit_deg:
        reason = (f"pose jumped {jump_m * 100:.1f} cm / {turn_deg:.1f} deg from its start "
                  f"(limits {limit_m * 100:.1f} cm / {limit_deg:.1f} deg)")
        return TrackingResult(initial.clone(), loss, iterations, True, reason, history)
    return TrackingResult(pose, loss, iterations, loss_history=history)


def _check_frame(color: torch.Tensor, depth: torch.Tensor, K: torch.Tensor, camera_from_world: torch.Tensor) -> None:
    if depth.dim() != 2:
        raise ValueError(f"depth: expected shape [H, W], got {list(depth.shape)}")
    if tuple(color.shape) != (*depth.shape, 3):
        raise ValueError(f"color: expected shape {[*depth.shape, 3]}, got {list(color.shape)}")
    if tuple(K.shape) != (3, 3):
        raise ValueError(f"K: expected shape [3, 3], got {list(K.shape)}")
    if tuple(camera_from_world.shape) != (4, 4):
        raise ValueError(f"initial_camera_from_world: expected shape [4, 4], got {list(camera_from_world.shape)}")
