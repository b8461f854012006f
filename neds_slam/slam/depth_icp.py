"""Point-to-plane ICP of two depth images, the geometry shared by tracking and loop verification.

A depth image becomes a pyramid of points and normals (`depth_pyramid`); `icp_pose` aligns a source pyramid
to a reference one, seen from a known pose, by projective data association (KinectFusion's: a source point is
matched to the reference pixel it projects to) and Gauss-Newton steps with Huber weights, coarse to fine,
with no host read in the loop; the result is read once, to judge it (`IcpResult.accepted`).

Tracking (`neds_slam.slam.front_end.icp`) uses it against the map's rendered depth; loop verification
(`neds_slam.slam.back_end.loop_closure`) against an old keyframe's measured depth. It lives at slam's shared
level so that the two ends need not import each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import warp as wp

from neds_slam.configs import IcpConfig
from neds_slam.kernels import icp as kernels
from neds_slam.common.poses import invert_rigid
from wsplat import launcher

#: A block whose largest depth exceeds its smallest by more than this ratio straddles a depth edge: its
#: mean would be a surface that is not there (a Kinect's 1-2 cm noise at 2 m is ~1 %), so it is invalid.
DEPTH_EDGE_RATIO = 1.1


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
    `depth_level`).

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


def depth_level(depth: torch.Tensor, K: torch.Tensor, factor: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The depth of `coarse_frame` alone: (depth [H // factor, W // factor] in metres, 0 where invalid,
    and its intrinsics K [3, 3]); the inputs themselves for factor 1."""
    _check_factor(factor, depth)
    if factor == 1:
        return depth, K
    height, width = depth.shape
    crop_h, crop_w = height - height % factor, width - width % factor
    blocks = depth[:crop_h, :crop_w].reshape(crop_h // factor, factor, crop_w // factor, factor)
    nearest = blocks.amin(dim=(1, 3))
    farthest = blocks.amax(dim=(1, 3))
    mean = blocks.mean(dim=(1, 3))
    valid = (nearest > 0) & (farthest <= nearest * DEPTH_EDGE_RATIO)
    coarse_depth = torch.where(valid, mean, torch.zeros_like(mean))
    coarse_K = K.clone()
    coarse_K[0, 0] = K[0, 0] / factor
    coarse_K[0, 1] = K[0, 1] / factor
    coarse_K[1, 1] = K[1, 1] / factor
    coarse_K[0, 2] = (K[0, 2] + 0.5) / factor - 0.5
    coarse_K[1, 2] = (K[1, 2] + 0.5) / factor - 0.5
    return coarse_depth.contiguous(), coarse_K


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


def _check_factor(factor: int, depth: torch.Tensor) -> None:
    if isinstance(factor, bool) or not isinstance(factor, int) or factor < 1:
        raise ValueError(f"factor: expected an integer >= 1, got {factor!r}")
    height, width = depth.shape
    if height < factor or width < factor:
        raise ValueError(f"factor: {factor} is larger than the {width} x {height} frame")
