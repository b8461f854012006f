"""Geometric tracking: a frame's pose by projective point-to-plane ICP of its depth against the map's
rendered depth, coarse to fine, as the start of the photometric refinement (`neds_slam.slam.front_end.tracking`).

The photometric loss has a narrow basin on real frames: a hand-held camera that turns faster than the
constant-velocity guess expects starts it several centimetres off, and motion blur and exposure changes
flatten it further. Depth constrains the pose from the geometry alone, over a much wider basin (matches
are searched by projection, KinectFusion's data association, with nothing to converge to but the surfaces).

The reference is the map rendered once at the tracking's start pose (its depth over its silhouette, where
the silhouette is nearly 1); the frame's points are matched by projecting them into it. Each level runs a
fixed number of Gauss-Newton steps with Huber weights on the residuals, with no host read in the loop; the
result is read once, to judge it (`IcpResult.accepted`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import warp as wp

import wsplat
from neds_slam.configs import IcpConfig
from neds_slam.slam.map.gaussian_map import RenderTensors
from neds_slam.kernels import icp as kernels
from neds_slam.common.poses import invert_rigid
from neds_slam.slam.front_end.pyramid import depth_level
from wsplat import launcher


@dataclass(frozen=True)
class DepthLevel:
    """One pyramid level of a depth image as points.

    Attributes:
        vertices: [H * W, 3] camera-frame points in metres (0 where the depth is invalid).
        normals: [H * W, 3] unit normals facing the camera (0 where unknown: invalid or at a depth edge).
        width, height: the level's size in pixels.
        intrinsics: (fx, fy, cx, cy) in pixels at this level.
    """

    vertices: torch.Tensor
    normals: torch.Tensor
    width: int
    height: int
    intrinsics: tuple[float, float, float, float]


@dataclass(frozen=True)
class IcpResult:
    """What ICP found for one frame.

    Attributes:
        camera_from_world: [4, 4] the pose ICP reached (whether or not accepted).
        inlier_fraction: matched pixels at the finest level over the frame's pixels with a normal.
        rms_residual_m: the weighted root-mean-square point-to-plane residual of the matches, metres.
        accepted: whether the pose is good enough to start the photometric refinement from.
        reason: why it was not accepted, else None.
    """

    camera_from_world: torch.Tensor
    inlier_fraction: float
    rms_residual_m: float
    accepted: bool
    reason: str | None = None


def depth_pyramid(depth: torch.Tensor, K: torch.Tensor, levels: int, edge_fraction: float) -> list[DepthLevel]:
    """The depth image's points and normals at `levels` sizes, finest first (factors 1, 2, 4, ...;
    `neds_slam.slam.front_end.pyramid.depth_level`).

    Args:
        depth: [H, W] depth in metres, 0 where invalid (float32).
        K: [3, 3] pinhole intrinsics in pixels.
        levels: how many levels (>= 1).
        edge_fraction: neighbours further apart in depth than this fraction of it are not one surface.
    """
    pyramid = []
    K_host = K.detach().to("cpu", torch.float64)  # one read of K: each level's intrinsics are then host numbers
    for level in range(levels):
        level_depth, level_K = depth_level(depth, K_host, 2 ** level)
        pyramid.append(vertex_normal_maps(level_depth, level_K, edge_fraction))
    return pyramid


def vertex_normal_maps(depth: torch.Tensor, K: torch.Tensor, edge_fraction: float) -> DepthLevel:
    """One level's points and normals (`kernels.compute_vertex_normal_maps`) from depth [H, W] in metres
    and K [3, 3] (read once; a CPU K costs no device synchronisation)."""
    height, width = depth.shape
    k = K.tolist()
    intrinsics = (k[0][0], k[1][1], k[0][2], k[1][2])
    vertices = torch.empty(height * width, 3, dtype=torch.float32, device=depth.device)
    normals = torch.empty_like(vertices)
    view = launcher.array_view
    launcher.launch(kernels.compute_vertex_normal_maps, (height * width,),
                    [view(depth.contiguous().view(-1)), width, height, wp.vec4(*intrinsics), float(edge_fraction)],
                    [view(vertices, wp.vec3), view(normals, wp.vec3)], launcher.warp_device(depth.device))
    return DepthLevel(vertices, normals, width, height, intrinsics)


def rendered_depth(gaussians: RenderTensors, camera_from_world: torch.Tensor, K: torch.Tensor, width: int, height: int,
                   alpha_threshold: float) -> torch.Tensor:
    """The map's surface depth [H, W] in metres seen from camera_from_world [4, 4]: the render's depth over
    its silhouette where the silhouette exceeds alpha_threshold, else 0 (no gradient)."""
    with torch.no_grad():
        out = wsplat.render(gaussians.means, gaussians.opacities, gaussians.colors, camera_from_world, K, width, height,
                            radii=gaussians.radii)
        seen = out.alpha > alpha_threshold
        return torch.where(seen, out.depth / out.alpha.clamp_min(1e-6), torch.zeros_like(out.depth))


def icp_pose(source: list[DepthLevel], reference: list[DepthLevel], reference_camera_from_world: torch.Tensor,
             start_camera_from_world: torch.Tensor, config: IcpConfig) -> IcpResult:
    """The frame's camera_from_world by point-to-plane ICP of its points (`source`) against the map's
    (`reference`, seen from reference_camera_from_world), coarse to fine from start_camera_from_world.

    Args:
        source: the frame's `depth_pyramid`, finest first.
        reference: the map's `depth_pyramid` at the reference pose, the same levels.
        reference_camera_from_world: [4, 4] the pose the reference was rendered at.
        start_camera_from_world: [4, 4] where ICP starts (the motion model's guess).
        config: the ICP settings.

    Returns:
        The pose reached and whether it is accepted (see `IcpConfig.min_inlier_fraction`); one host read.
    """
    # reference_from_current maps the frame's points into the reference camera; it starts at the start pose.
    reference_from_current = (reference_camera_from_world @ invert_rigid(start_camera_from_world)).double()
    for level in reversed(range(len(source))):
        scale = 2 ** level  # a coarser level starts further off: its match radius doubles per level
        for _ in range(config.iterations):
            rows = _rows(source[level], reference[level], reference_from_current, config, scale)
            reference_from_current = _step(rows, config.damping) @ reference_from_current
    rows = _rows(source[0], reference[0], reference_from_current, config, 1)
    camera_from_world = (invert_rigid(reference_from_current) @ reference_camera_from_world.double()).float()
    return _judge(rows, source[0], camera_from_world, config)


def _rows(source: DepthLevel, reference: DepthLevel, reference_from_current: torch.Tensor, config: IcpConfig,
          scale: int) -> torch.Tensor:
    """[N, 8] rows (`kernels.IcpRow`) of the source pixels against the reference under reference_from_current."""
    rows = torch.empty(source.vertices.shape[0], 8, dtype=torch.float32, device=source.vertices.device)
    transform = reference_from_current.float().reshape(1, 4, 4).contiguous()
    view = launcher.array_view
    launcher.launch(kernels.point_to_plane_rows, (source.vertices.shape[0],),
                    [view(source.vertices, wp.vec3), view(source.normals, wp.vec3), view(reference.vertices, wp.vec3),
                     view(reference.normals, wp.vec3), reference.width, reference.height, wp.vec4(*reference.intrinsics),
                     view(transform, wp.mat44), float(config.max_distance_m * scale), math.cos(math.radians(config.max_normal_angle_deg)),
                     float(config.huber_m)],
                    [view(rows, kernels.IcpRow)], launcher.warp_device(source.vertices.device))
    return rows


def _step(rows: torch.Tensor, damping: float) -> torch.Tensor:
    """The [4, 4] float64 increment of one Gauss-Newton step on the weighted point-to-plane residuals:
    (J^T W J + damping mean(diag) I) x = -J^T W r, x = (w, t), applied as [R(w), t]."""
    jacobian = rows[:, :6].double()
    residual = rows[:, 6].double()
    weight = rows[:, 7].double()
    weighted = jacobian * weight[:, None]
    normal = weighted.T @ jacobian
    gradient = weighted.T @ residual
    # Damping keeps the directions the geometry leaves free (a camera facing one wall slides along it)
    # where they were, for the photometric refinement to settle; it also keeps an empty system solvable.
    regulariser = damping * normal.diagonal().mean().clamp_min(1e-12)
    eye = torch.eye(6, dtype=torch.float64, device=rows.device)
    # solve_ex: no error check, which would read the result back to the host each step.
    x = -torch.linalg.solve_ex(normal + regulariser * eye, gradient)[0]
    increment = torch.eye(4, dtype=torch.float64, device=rows.device)
    increment[:3, :3] = _rotation(x[:3])
    increment[:3, 3] = x[3:]
    return increment


def _rotation(axis_angle: torch.Tensor) -> torch.Tensor:
    """Rodrigues' rotation [3, 3] of an axis-angle vector [3] (radians), without a host read."""
    angle = torch.linalg.vector_norm(axis_angle)
    small = angle < 1e-12
    safe = torch.where(small, torch.ones_like(angle), angle)
    k = axis_angle / safe
    zero = torch.zeros((), dtype=axis_angle.dtype, device=axis_angle.device)
    cross = torch.stack([torch.stack([zero, -k[2], k[1]]), torch.stack([k[2], zero, -k[0]]),
                         torch.stack([-k[1], k[0], zero])])
    eye = torch.eye(3, dtype=axis_angle.dtype, device=axis_angle.device)
    rotation = eye + torch.sin(angle) * cross + (1.0 - torch.cos(angle)) * (cross @ cross)
    return torch.where(small, eye, rotation)


def _judge(rows: torch.Tensor, source: DepthLevel, camera_from_world: torch.Tensor, config: IcpConfig) -> IcpResult:
    """Accept the pose when enough of the frame's pixels with a normal found a match and the pose is finite."""
    weight = rows[:, 7]
    with torch.no_grad():
        stats = torch.stack([(weight > 0).sum().float(), (source.normals.abs().sum(dim=1) > 0).sum().float(),
                             (weight * rows[:, 6] ** 2).sum(), weight.sum(),
                             torch.isfinite(camera_from_world).all().float()]).tolist()  # the one host read
    matched, with_normal, weighted_square, total_weight, finite = stats
    fraction = matched / max(with_normal, 1.0)
    rms = math.sqrt(weighted_square / total_weight) if total_weight > 0 else float("nan")
    if not finite:
        return IcpResult(camera_from_world, fraction, rms, False, "non-finite pose")
    if fraction < config.min_inlier_fraction:
        return IcpResult(camera_from_world, fraction, rms, False,
                         f"{100 * fraction:.0f} % of the pixels matched (under {100 * config.min_inlier_fraction:.0f} %)")
    return IcpResult(camera_from_world, fraction, rms, True)
