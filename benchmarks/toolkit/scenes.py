"""The one scene builder of the benchmarks: the "room" (Gaussians on the walls of a box room seen through
Replica's camera), a render case over it (parameters requiring grad, the camera, fixed cotangents), and
the small camera motions the SLAM benchmarks start from."""

from __future__ import annotations

import math

import torch

ROOM_MIN = (-3.0, -2.0, 0.5)
ROOM_MAX = (3.0, 2.0, 6.0)
REPLICA_WIDTH, REPLICA_HEIGHT, REPLICA_FOCAL = 1200, 680, 600.0


def replica_camera(width: int = REPLICA_WIDTH, height: int = REPLICA_HEIGHT) -> torch.Tensor:
    """K [3, 3] of Replica's camera (f = 600 px at 1200 x 680), scaled to width x height, centred."""
    f = REPLICA_FOCAL * width / REPLICA_WIDTH
    return torch.tensor([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])


def room_gaussians(n: int, *, focal: float, seed: int = 0, device="cpu") -> dict[str, torch.Tensor]:
    """n isotropic Gaussians spread by area over the five faces of the room the origin looks into.

    The room is the box [-3, 3] x [-2, 2] x [0.5, 6] m without its near face (z = 0.5), seen from the origin
    looking +z. Radii r = z / focal * U(0.5, 1.5) (about a pixel), opacity U(0.2, 1), colours U(0, 1).

    Returns:
        means [n, 3] (world, m), radii [n] (m), opacities [n], colors [n, 3], on `device`.
    """
    gen = torch.Generator().manual_seed(seed)
    lo, hi = torch.tensor(ROOM_MIN), torch.tensor(ROOM_MAX)
    size = hi - lo
    # faces: x = -3, x = 3 (side walls), y = -2, y = 2 (ceiling, floor), z = 6 (back wall)
    areas = torch.tensor([size[1] * size[2], size[1] * size[2], size[0] * size[2], size[0] * size[2], size[0] * size[1]])
    face = torch.multinomial(areas / areas.sum(), n, replacement=True, generator=gen)
    points = lo + torch.rand(n, 3, generator=gen) * size
    fixed_axis = torch.tensor([0, 0, 1, 1, 2])[face]
    fixed_value = torch.stack([lo[0], hi[0], lo[1], hi[1], hi[2]])[face]
    points[torch.arange(n), fixed_axis] = fixed_value
    radii = points[:, 2] / focal * (0.5 + torch.rand(n, generator=gen))
    out = dict(means=points, radii=radii, opacities=0.2 + 0.8 * torch.rand(n, generator=gen),
               colors=torch.rand(n, 3, generator=gen))
    return {k: v.to(device) for k, v in out.items()}


def room_at_replica_camera(n: int, width: int, height: int, device, seed: int = 0
                           ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """(K [3, 3] of Replica's camera at width x height, the room's n Gaussians sized for its focal), on device."""
    K = replica_camera(width, height).to(device)
    return K, room_gaussians(n, focal=float(K[0, 0]), seed=seed, device=device)


def make_case(n: int, width: int, height: int, feature_dim: int, device: torch.device, seed: int = 0):
    """One render benchmark case: (params, camera_from_world, K, cotangents).

    params: the room's Gaussians (means, radii, opacities, colors, and `feature_dim` random features when
    asked), each requiring grad; camera_from_world: the identity [4, 4]; cotangents: fixed random images
    (color [H, W, 3], depth [H, W], features [H, W, D]) for a backward that reaches every output.
    """
    K, params = room_at_replica_camera(n, width, height, device, seed)
    if feature_dim:
        params["features"] = torch.rand(n, feature_dim, generator=torch.Generator().manual_seed(seed + 1)).to(device)
    params = {k: v.requires_grad_(True) for k, v in params.items()}
    gen = torch.Generator().manual_seed(seed + 2)
    cot = dict(color=torch.randn(height, width, 3, generator=gen).to(device),
               depth=torch.randn(height, width, generator=gen).to(device))
    if feature_dim:
        cot["features"] = torch.randn(height, width, feature_dim, generator=gen).to(device)
    return params, torch.eye(4, device=device), K, cot


def yaw_pose(degrees: float, *, x_m: float = 0.0, device="cpu") -> torch.Tensor:
    """camera_from_world [4, 4]: a turn of `degrees` about the camera's y axis and `x_m` metres along x."""
    a = math.radians(degrees)
    pose = torch.eye(4, device=device)
    pose[0, 0], pose[0, 2], pose[2, 0], pose[2, 2] = math.cos(a), math.sin(a), -math.sin(a), math.cos(a)
    pose[0, 3] = x_m
    return pose
