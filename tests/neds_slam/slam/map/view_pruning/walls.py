"""Hand-built maps for the view-consistency tests: an opaque wall of small Gaussians with gaps in it,
and Gaussians behind the gaps that only a camera looking straight through a gap sees."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.slam.view import View

WIDTH, HEIGHT = 96, 72
K = torch.tensor([[120.0, 0.0, 47.5], [0.0, 120.0, 35.5], [0.0, 0.0, 1.0]])
WALL_Z = 2.0
SPACING = 0.025


@dataclass
class WallScene:
    """The map and which of its rows are the wall and which the Gaussians behind its gaps."""

    gmap: GaussianMap
    wall: torch.Tensor  # [N] bool
    behind: torch.Tensor  # [N] bool


def wall_scene(gaps: list[tuple[float, float]], *, gap_half_m: float = 0.06, behind_z: float = 3.0,
               half_extent_m: float = 1.6, device="cpu") -> WallScene:
    """A square wall at z = WALL_Z (Gaussians every SPACING m, radius 0.6 x SPACING, opacity 0.95) with
    square gaps of half-size `gap_half_m` centred at `gaps` (x, y), and one Gaussian straight behind each
    gap's centre at `behind_z`, seen through it from the origin's camera (which looks down +z)."""
    steps = torch.arange(-half_extent_m, half_extent_m + 1e-6, SPACING)
    ys, xs = torch.meshgrid(steps, steps, indexing="ij")
    points = torch.stack([xs.reshape(-1), ys.reshape(-1), torch.full((xs.numel(),), WALL_Z)], dim=-1)
    keep = torch.ones(points.shape[0], dtype=torch.bool)
    for gx, gy in gaps:
        keep &= ~(((points[:, 0] - gx).abs() < gap_half_m) & ((points[:, 1] - gy).abs() < gap_half_m))
    wall = points[keep]
    behind = torch.tensor([[gx * behind_z / WALL_Z, gy * behind_z / WALL_Z, behind_z] for gx, gy in gaps]).reshape(-1, 3)
    means = torch.cat([wall, behind])
    radii = torch.cat([torch.full((wall.shape[0],), 0.6 * SPACING), torch.full((behind.shape[0],), 0.02)])
    opacities = torch.cat([torch.full((wall.shape[0],), 0.95), torch.full((behind.shape[0],), 0.9)])
    colors = torch.full((means.shape[0], 3), 0.5)
    gmap = GaussianMap.from_tensors(means.to(device), radii.to(device), opacities.to(device), colors.to(device))
    is_wall = torch.zeros(means.shape[0], dtype=torch.bool)
    is_wall[: wall.shape[0]] = True
    return WallScene(gmap, is_wall.to(device), (~is_wall).to(device))


def view(camera_from_world: torch.Tensor, index: int = 0, device="cpu") -> View:
    """A View at this pose whose depth reads the wall (the focal depth VCVP orbits about)."""
    return View(frame_index=index, color=torch.zeros(HEIGHT, WIDTH, 3, device=device),
                depth=torch.full((HEIGHT, WIDTH), WALL_Z, device=device),
                camera_from_world=camera_from_world.to(device))
