"""Densification (the paper's Eq. 5) and the first frame's initialisation: new Gaussians from pixels.

A pixel gets a new Gaussian where the map does not cover it (silhouette < T_s) or where the render lies
behind the measured surface by more than T_d (something new appeared in front of the map). Each new
Gaussian sits on the back-projected measured depth, with the pixel's color, radius depth / focal (one
pixel's footprint) and the configured opacity.
"""

from __future__ import annotations

import torch

import wsplat
from neds_slam.configs import DensifyConfig, DepthErrorMode, MapConfig
from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.common.poses import invert_rigid


def stride_mask(height: int, width: int, stride: int, device: torch.device) -> torch.Tensor:
    """[H, W] bool, True on every `stride`-th row and column (all True for stride 1)."""
    if stride < 1:
        raise ValueError(f"stride: must be >= 1, got {stride}")
    rows = torch.arange(height, device=device) % stride == 0
    cols = torch.arange(width, device=device) % stride == 0
    return rows[:, None] & cols[None, :]


def densify_mask(rendered_depth: torch.Tensor, rendered_alpha: torch.Tensor, depth: torch.Tensor,
                 config: DensifyConfig) -> torch.Tensor:
    """The paper's Eq. 5: [H, W] bool of pixels that need a new Gaussian.

    True where the measured depth is valid and either the silhouette is below T_s, or the rendered depth
    exceeds the measured one (render behind the surface) with |error| > T_d. With
    `DepthErrorMode.MEDIAN_MULTIPLE`, T_d is `depth_error_threshold` x the median error over valid pixels.

    Args:
        rendered_depth: [H, W] rendered depth (sum z w, metres).
        rendered_alpha: [H, W] rendered silhouette.
        depth: [H, W] measured depth in metres (0 = invalid).
        config: thresholds and the pixel stride.
    """
    if rendered_depth.shape != depth.shape or rendered_alpha.shape != depth.shape:
        raise ValueError(f"rendered_depth, rendered_alpha: expected shape {list(depth.shape)}, got "
                         f"{list(rendered_depth.shape)} and {list(rendered_alpha.shape)}")
    valid = depth > 0
    error = (rendered_depth - depth).abs()
    if config.depth_error_mode is DepthErrorMode.MEDIAN_MULTIPLE:
        valid_errors = torch.where(valid, error, torch.full_like(error, float("nan")))
        threshold = config.depth_error_threshold * torch.nanmedian(valid_errors).nan_to_num(0.0)
    else:
        threshold = torch.full((), config.depth_error_threshold, dtype=error.dtype, device=error.device)
    uncovered = rendered_alpha < config.silhouette_threshold
    in_front = (rendered_depth > depth) & (error > threshold)
    mask = valid & (uncovered | in_front)
    return mask & stride_mask(*depth.shape, config.pixel_stride, depth.device)


def depth_edges(depth: torch.Tensor, threshold: float) -> torch.Tensor:
    """[H, W] bool, True at valid pixels whose depth differs from a valid 3 x 3 neighbour's by more than
    `threshold` x their own depth (both sides of a depth discontinuity). Invalid neighbours are ignored.

    Args:
        depth: [H, W] metres, 0 = invalid.
        threshold: relative depth jump, > 0.
    """
    valid = depth > 0
    padded_max = torch.nn.functional.max_pool2d(depth[None, None], 3, stride=1, padding=1)[0, 0]
    far = torch.where(valid, depth, torch.full_like(depth, float("inf")))
    padded_min = -torch.nn.functional.max_pool2d(-far[None, None], 3, stride=1, padding=1)[0, 0]
    jump = torch.maximum(padded_max - depth, depth - padded_min)
    return valid & (jump > threshold * depth)


def backproject(depth: torch.Tensor, K: torch.Tensor, world_from_camera: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """World points [M, 3] of the masked pixels (row-major order) at their measured depth.

    Args:
        depth: [H, W] camera z in metres.
        K: [3, 3] intrinsics in pixels (pixel (u, v) centred at (u, v)).
        world_from_camera: [4, 4].
        mask: [H, W] bool.
    """
    v, u = torch.nonzero(mask, as_tuple=True)
    z = depth[v, u]
    x = (u.to(z.dtype) - K[0, 2]) / K[0, 0] * z
    y = (v.to(z.dtype) - K[1, 2]) / K[1, 1] * z
    points_camera = torch.stack([x, y, z], dim=-1)
    return points_camera @ world_from_camera[:3, :3].T + world_from_camera[:3, 3]


def add_gaussians_from_pixels(gmap: GaussianMap, color: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
                              world_from_camera: torch.Tensor, mask: torch.Tensor, config: MapConfig,
                              semantics: torch.Tensor | None = None, codes: torch.Tensor | None = None,
                              anchor: int | None = None) -> int:
    """Append one Gaussian per masked pixel; returns how many were added.

    Args:
        gmap: the map to grow.
        color: [H, W, 3] RGB in [0, 1].
        depth: [H, W] metres (only pixels with depth > 0 are used).
        K: [3, 3] intrinsics in pixels.
        world_from_camera: [4, 4] the frame's pose.
        mask: [H, W] bool of candidate pixels.
        config: initial opacity and radius scale, and which depth edges to skip.
        semantics: [H, W] int64 class ids, stored as labels when the map has labels.
        codes: [H, W, D] per-pixel semantic codes, the new Gaussians' features (zeros when None).
        anchor: frame index of the keyframe the new Gaussians move with (when the map has anchors; -1 when None).
    """
    mask = mask & (depth > 0)
    if config.depth_edge_threshold > 0:
        mask = mask & ~depth_edges(depth, config.depth_edge_threshold)
    means = backproject(depth, K, world_from_camera, mask)
    count = means.shape[0]
    if count == 0:
        return 0
    z = depth[mask]
    focal = 0.5 * (K[0, 0] + K[1, 1])
    radii = config.radius_scale * z / focal
    opacities = torch.full_like(z, config.initial_opacity)
    labels = None
    if gmap.labels is not None:
        labels = semantics[mask].to(torch.int64) if semantics is not None else torch.full_like(z, -1, dtype=torch.int64)
    features = codes[mask] if codes is not None else None
    anchors = None
    if gmap.anchors is not None:
        anchors = torch.full((count,), -1 if anchor is None else int(anchor), dtype=torch.int64, device=depth.device)
    gmap.append(means, radii, opacities, color[mask], features, labels, anchors)
    return count


def initialise_map(gmap: GaussianMap, color: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
                   world_from_camera: torch.Tensor, config: MapConfig, semantics: torch.Tensor | None = None,
                   codes: torch.Tensor | None = None, anchor: int | None = None) -> int:
    """Seed an empty map from the first frame: a Gaussian per `init_pixel_stride`-th valid-depth pixel
    (anchored to `anchor`, the first keyframe's frame index, when the map has anchors)."""
    mask = stride_mask(*depth.shape, config.init_pixel_stride, depth.device)
    return add_gaussians_from_pixels(gmap, color, depth, K, world_from_camera, mask, config, semantics, codes, anchor)


def densify_frame(gmap: GaussianMap, color: torch.Tensor, depth: torch.Tensor, K: torch.Tensor,
                  camera_from_world: torch.Tensor, config: DensifyConfig, map_config: MapConfig,
                  semantics: torch.Tensor | None = None, codes: torch.Tensor | None = None,
                  anchor: int | None = None) -> int:
    """Render the map at the frame's pose and add Gaussians where Eq. 5 says; returns how many were added.

    Args:
        gmap: the map to grow.
        color: [H, W, 3] measured RGB in [0, 1].
        depth: [H, W] measured depth in metres (0 = invalid).
        K: [3, 3] intrinsics in pixels.
        camera_from_world: [4, 4] the frame's (tracked) pose.
        config: Eq. 5's thresholds.
        map_config: initial opacity and radius of new Gaussians.
        semantics: [H, W] class ids for the new Gaussians' labels (when the map has labels).
        codes: [H, W, D] per-pixel codes for the new Gaussians' features.
        anchor: frame index of the keyframe the new Gaussians move with (the frame itself when it is a
            keyframe, else its reference keyframe), recorded when the map has anchors.
    """
    height, width = depth.shape
    if gmap.num_gaussians == 0:
        mask = (depth > 0) & stride_mask(height, width, config.pixel_stride, depth.device)
    else:
        g = gmap.render_tensors()
        with torch.no_grad():
            out = wsplat.render(g.means, g.opacities, g.colors, camera_from_world.detach(), K, width, height, radii=g.radii)
        mask = densify_mask(out.depth, out.alpha, depth, config)
    return add_gaussians_from_pixels(gmap, color, depth, K, invert_rigid(camera_from_world.detach()), mask, map_config,
                                     semantics, codes, anchor)
