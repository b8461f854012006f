"""The view-consistency test for outlier Gaussians (VCVP against virtual cameras, RCVP against real ones).

A Gaussian is an outlier of a checked keyframe when the keyframe's real view sees it (its largest blend
weight there, `wsplat.visibility`, is at least `visible_weight`) while every checking view that can judge
it sees it at most faintly (below `hidden_fraction` of its real-view weight), and at least one checking
view can judge it. A view
judges a Gaussian when the Gaussian's centre lies in front of it and inside its image shrunk by
`frame_margin`: leaving a view's frame is no evidence either way, and without at least one judging view
RCVP would remove every part of a new keyframe that no older keyframe shows. Visibility is
occlusion-aware, so a Gaussian behind a surface, seen from the keyframe only through a gap or past an
edge, is hidden from the orbited views.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import torch

import wsplat
from neds_slam.configs import ViewPruningConfig, ViewPruningMethod
from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.slam.view import View
from neds_slam.slam.map.view_pruning.virtual_cameras import focal_depth_m, virtual_cameras

#: Cameras x Gaussians per visibility call: a call's buffers take ~92 bytes per pair (1.5 GB here) plus
#: ~16 bytes per tile intersection, so a window of ten keyframes with four virtual views each over
#: millions of Gaussians goes in several calls.
MAX_CAMERA_GAUSSIANS = 16_000_000
#: Camera-frame points judging_mask holds at once (12 bytes each).
MAX_JUDGED_POINTS = 4_000_000


def judging_mask(means: torch.Tensor, cameras_from_world: torch.Tensor, K: torch.Tensor, width: int, height: int,
                 frame_margin: float, near: float = 0.01) -> torch.Tensor:
    """[C, N] bool: each Gaussian's centre (means [N, 3], world metres) lies in front of camera c (camera z
    > near) and projects inside its image shrunk by `frame_margin` x width on every side (K [3, 3] pixels).
    Computed a few cameras at a time: the camera-frame points of all C cameras at once would take
    12 C N bytes (480 MB for the 40 virtual cameras of a ten-keyframe VCVP window over a million Gaussians)."""
    margin = frame_margin * width
    per_chunk = max(1, MAX_JUDGED_POINTS // max(1, means.shape[0]))
    masks = []
    for start in range(0, cameras_from_world.shape[0], per_chunk):
        cameras = cameras_from_world[start:start + per_chunk]
        points = means[None] @ cameras[:, :3, :3].transpose(-1, -2) + cameras[:, None, :3, 3]
        z = points[..., 2]
        safe_z = torch.where(z > near, z, torch.ones_like(z))
        u = K[0, 0] * points[..., 0] / safe_z + K[0, 2]
        v = K[1, 1] * points[..., 1] / safe_z + K[1, 2]
        masks.append((z > near) & (u >= margin - 0.5) & (u < width - 0.5 - margin) & (v >= margin - 0.5)
                     & (v < height - 0.5 - margin))
    return masks[0] if len(masks) == 1 else torch.cat(masks)


def inconsistent(seen: torch.Tensor, check_weights: torch.Tensor, judged: torch.Tensor, visible_weight: float,
                 hidden_fraction: float) -> torch.Tensor:
    """[N] bool outliers of one keyframe.

    Args:
        seen: [N] the keyframe's real-view visibility (largest blend weight).
        check_weights: [V, N] the checking views' visibility.
        judged: [V, N] which checking view can judge which Gaussian (judging_mask).
        visible_weight, hidden_fraction: the thresholds (see the module docstring).
    """
    hidden_where_judged = ((check_weights < hidden_fraction * seen) | ~judged).all(dim=0)
    return (seen >= visible_weight) & judged.any(dim=0) & hidden_where_judged


def _visibility(gmap: GaussianMap, cameras_from_world: torch.Tensor, K: torch.Tensor, width: int,
                height: int) -> torch.Tensor:
    """[C, N] visibility of the map from the cameras, in calls of at most MAX_CAMERA_GAUSSIANS pairs."""
    g = gmap.render_tensors()
    per_call = max(1, MAX_CAMERA_GAUSSIANS // max(1, gmap.num_gaussians))
    parts = [wsplat.visibility(g.means, g.opacities, cameras_from_world[i:i + per_call], K, width, height,
                               radii=g.radii).visibility
             for i in range(0, cameras_from_world.shape[0], per_call)]
    return parts[0] if len(parts) == 1 else torch.cat(parts)


@dataclass(frozen=True)
class ViewConsistency:
    """Finds outlier Gaussians of the checked keyframes by VCVP or RCVP (`config.method`)."""

    config: ViewPruningConfig

    @property
    def enabled(self) -> bool:
        return self.config.method is not ViewPruningMethod.NONE

    def checked(self, window: Sequence[View]) -> Sequence[View]:
        """The keyframes checked: the window's first `config.keyframes` (the new keyframe first)."""
        return window[: self.config.keyframes]  # >= 1 (ViewPruningConfig checks it)

    def outliers(self, gmap: GaussianMap, window: Sequence[View], K: torch.Tensor, width: int, height: int) -> torch.Tensor:
        """[N] bool, the union of the checked keyframes' outliers (all False when the method is none)."""
        if not self.enabled or gmap.num_gaussians == 0 or not window:
            return torch.zeros(gmap.num_gaussians, dtype=torch.bool, device=gmap.device)
        if self.config.method is ViewPruningMethod.VCVP:
            return self.virtual_view_outliers(gmap, self.checked(window), K, width, height)
        return self.real_view_outliers(gmap, window, K, width, height)

    def virtual_view_outliers(self, gmap: GaussianMap, keyframes: Sequence[View], K: torch.Tensor, width: int,
                              height: int) -> torch.Tensor:
        """VCVP: each keyframe against its own virtual cameras, all rendered in one visibility pass."""
        c = self.config
        device = gmap.device
        real = torch.stack([view.camera_from_world for view in keyframes]).to(device)
        depths = torch.stack([focal_depth_m(view.depth) for view in keyframes]).to(device)
        virtual = virtual_cameras(real, depths, c.theta_deg, c.virtual_views)  # [F, V, 4, 4]
        cameras = torch.cat([real[:, None], virtual], dim=1)  # [F, 1 + V, 4, 4]
        frames, per_frame = cameras.shape[:2]
        weights = _visibility(gmap, cameras.reshape(-1, 4, 4), K, width, height).view(frames, per_frame, -1)
        judged = judging_mask(gmap.means, virtual.reshape(-1, 4, 4), K, width, height, c.frame_margin)
        judged = judged.view(frames, per_frame - 1, -1)
        outliers = torch.zeros(gmap.num_gaussians, dtype=torch.bool, device=device)
        for f in range(frames):
            outliers |= inconsistent(weights[f, 0], weights[f, 1:], judged[f], c.visible_weight, c.hidden_fraction)
        return outliers

    def real_view_outliers(self, gmap: GaussianMap, window: Sequence[View], K: torch.Tensor, width: int,
                           height: int) -> torch.Tensor:
        """RCVP: each checked keyframe against the window's other real views."""
        c = self.config
        device = gmap.device
        if len(window) < 2:
            return torch.zeros(gmap.num_gaussians, dtype=torch.bool, device=device)
        cameras = torch.stack([view.camera_from_world for view in window]).to(device)
        weights = _visibility(gmap, cameras, K, width, height)
        judged = judging_mask(gmap.means, cameras, K, width, height, c.frame_margin)
        outliers = torch.zeros(gmap.num_gaussians, dtype=torch.bool, device=device)
        for f in range(len(self.checked(window))):
            others = [i for i in range(len(window)) if i != f]
            outliers |= inconsistent(weights[f], weights[others], judged[others], c.visible_weight, c.hidden_fraction)
        return outliers
