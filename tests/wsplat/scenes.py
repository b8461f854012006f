"""Random tiny scenes for the renderer tests: Gaussians in front of one or a few cameras."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch


@dataclass
class TinyScene:
    """Arguments of one wsplat.render call; `kwargs` holds the keyword-only ones."""

    means: torch.Tensor
    opacities: torch.Tensor
    colors: torch.Tensor
    camera_from_world: torch.Tensor
    K: torch.Tensor
    width: int
    height: int
    kwargs: dict = field(default_factory=dict)

    def args(self) -> tuple:
        return (self.means, self.opacities, self.colors, self.camera_from_world, self.K, self.width, self.height)

    def to(self, device, dtype=None) -> "TinyScene":
        move = lambda t: t.to(device=device, dtype=dtype if (dtype and t.is_floating_point()) else t.dtype)  # noqa: E731
        return TinyScene(move(self.means), move(self.opacities), move(self.colors), move(self.camera_from_world),
                         move(self.K), self.width, self.height, {k: move(v) for k, v in self.kwargs.items()})


def yaw_camera(angle: float, offset_x: float) -> torch.Tensor:
    """camera_from_world [4, 4] rotated by `angle` rad about y and shifted by `offset_x` m."""
    view = torch.eye(4)
    c, s = math.cos(angle), math.sin(angle)
    view[:3, :3] = torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    view[0, 3] = offset_x
    return view


def make_scene(*, n: int = 60, width: int = 40, height: int = 30, isotropic: bool = True, feature_dim: int = 0,
               cameras: int = 1, background: bool = False, seed: int = 0) -> TinyScene:
    """Gaussians about 2 m in front of the camera, a few pixels to a few tens of pixels across."""
    gen = torch.Generator().manual_seed(seed)
    rand = lambda *s: torch.rand(*s, generator=gen)  # noqa: E731
    means = torch.randn(n, 3, generator=gen) * torch.tensor([0.6, 0.45, 0.3]) + torch.tensor([0.0, 0.0, 2.0])
    kwargs = {}
    if isotropic:
        kwargs["radii"] = rand(n) * 0.08 + 0.02
    else:
        kwargs["scales"] = rand(n, 3) * 0.08 + 0.01
        kwargs["quats"] = torch.randn(n, 4, generator=gen)
    if feature_dim:
        kwargs["features"] = torch.randn(n, feature_dim, generator=gen)
    if background:
        kwargs["background"] = torch.tensor([0.2, 0.5, 0.9])
    K = torch.tensor([[30.0, 0.0, (width - 1) / 2], [0.0, 32.0, (height - 1) / 2], [0.0, 0.0, 1.0]])
    views = [yaw_camera(0.12 * c, 0.1 * c) for c in range(cameras)]
    view = torch.stack(views) if cameras > 1 else views[0]
    return TinyScene(means, rand(n) * 0.85 + 0.1, rand(n, 3), view, K, width, height, kwargs)
