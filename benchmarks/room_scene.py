"""The "room" benchmark scene: Gaussians on the walls of a box room seen through Replica's camera."""

from __future__ import annotations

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
