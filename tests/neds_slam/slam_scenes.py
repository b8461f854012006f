"""Tiny analytic RGB-D scenes shared by the neds_slam tests (a textured tilted plane, a textured box room)."""

from __future__ import annotations

import torch

from neds_slam.slam.map.gaussian_map import GaussianMap


def intrinsics(width: int = 64, height: int = 48, focal: float = 50.0, device="cpu") -> torch.Tensor:
    """[3, 3] pinhole K with the principal point at the image centre."""
    return torch.tensor([[focal, 0.0, (width - 1) / 2], [0.0, focal, (height - 1) / 2], [0.0, 0.0, 1.0]], device=device)


def texture(points: torch.Tensor) -> torch.Tensor:
    """A smooth RGB pattern [P, 3] in [0.1, 0.9] of world points [P, 3] (gradients for photometric terms)."""
    x, y, z = points.unbind(-1)
    return torch.stack([0.5 + 0.4 * torch.sin(8 * x + 2 * z), 0.5 + 0.4 * torch.cos(9 * y - 3 * z),
                        0.5 + 0.3 * torch.sin(6 * (x + y) + z)], dim=-1)


def plane_frame(width: int = 64, height: int = 48, focal: float = 50.0, device="cpu") -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(color [H, W, 3], depth [H, W] m, K) of a textured plane z = 2 + 0.01 u seen by the identity camera."""
    K = intrinsics(width, height, focal, device)
    v, u = torch.meshgrid(torch.arange(height, dtype=torch.float32, device=device),
                          torch.arange(width, dtype=torch.float32, device=device), indexing="ij")
    depth = 2.0 + 0.01 * u
    points = torch.stack([(u - K[0, 2]) / focal * depth, (v - K[1, 2]) / focal * depth, depth], dim=-1)
    return texture(points.reshape(-1, 3)).reshape(height, width, 3), depth, K


def room_map(spacing: float = 0.05, device="cpu", seed: int = 0) -> GaussianMap:
    """A dense textured box room [-1.5, 1.5] x [-1.1, 1.1] x [0, 3] m (five walls, open behind z = 0).

    Each Gaussian is pushed off its wall by up to 1 cm at random: exactly coplanar Gaussians tie in depth,
    and a tiny rotation would then flip their compositing order, a discontinuity no optimiser can follow.
    """
    generator = torch.Generator().manual_seed(seed)
    walls = []
    half = (1.5, 1.1, 1.5)
    for axis, value in ((2, 3.0), (0, -half[0]), (0, half[0]), (1, -half[1]), (1, half[1])):
        others = [a for a in range(3) if a != axis]
        grids = []
        for a in others:
            lo, hi = (-half[a], half[a]) if a != 2 else (0.0, 3.0)
            grids.append(torch.arange(lo, hi + 1e-6, spacing))
        ga, gb = torch.meshgrid(*grids, indexing="ij")
        points = torch.zeros(ga.numel(), 3)
        points[:, others[0]], points[:, others[1]], points[:, axis] = ga.reshape(-1), gb.reshape(-1), value
        points[:, axis] += (torch.rand(points.shape[0], generator=generator) - 0.5) * 0.02
        walls.append(points)
    means = torch.cat(walls).to(device)
    n = means.shape[0]
    return GaussianMap.from_tensors(means, torch.full((n,), 0.6 * spacing, device=device),
                                    torch.full((n,), 0.95, device=device), texture(means))
