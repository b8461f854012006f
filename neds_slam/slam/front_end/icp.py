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

import torch

import wsplat
from neds_slam.slam.map.gaussian_map import RenderTensors
# The depth-only ICP lives at slam's shared level (loop verification uses it too); its names stay importable here.
from neds_slam.slam.depth_icp import (DepthLevel, IcpResult, _judge, _rotation, _rows, _step, depth_level, depth_pyramid,  # noqa: F401
                                      icp_pose, vertex_normal_maps)


def rendered_depth(gaussians: RenderTensors, camera_from_world: torch.Tensor, K: torch.Tensor, width: int, height: int,
                   alpha_threshold: float) -> torch.Tensor:
    """The map's surface depth [H, W] in metres seen from camera_from_world [4, 4]: the render's depth over
    its silhouette where the silhouette exceeds alpha_threshold, else 0 (no gradient)."""
    with torch.no_grad():
        out = wsplat.render(gaussians.means, gaussians.opacities, gaussians.colors, camera_from_world, K, width, height,
                            radii=gaussians.radii)
        seen = out.alpha > alpha_threshold
        return torch.where(seen, out.depth / out.alpha.clamp_min(1e-6), torch.zeros_like(out.depth))
