"""`GaussianSplats`: an anisotropic Gaussian container, the common currency of the exporters and the renderer.

`GaussianMap` (the SLAM map) is isotropic; 3DGS PLY files from other tools are not. Both convert to this one
type, which is what `write_ply`, `write_usd` and `neds-slam render` consume. Quantities are stored in the
parametrisation of the 3DGS PLY layout (log scales, opacity logits) so that map -> PLY -> map is exact up to
float32 rounding of the colour's SH transform; the activated values are derived properties.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from neds_slam.export.errors import ExportError

# Degree-0 real spherical-harmonic basis constant: colour = 0.5 + SH_C0 * f_dc (the 3DGS convention).
SH_C0 = 0.28209479177387814


@dataclass(frozen=True)
class GaussianSplats:
    """N anisotropic Gaussians (all tensors on one device, float32 unless noted).

    Attributes:
        means: [N, 3] centres, world frame, metres.
        log_scales: [N, 3] natural log of the standard deviations along the Gaussian's local axes, metres.
        quats: [N, 4] wxyz rotation from the Gaussian's local axes to the world frame; need not be unit.
        opacity_logits: [N] logit of the peak opacity.
        colors: [N, 3] RGB, nominally in [0, 1] (a PLY's degree-0 SH may fall outside; clamp when drawing).
        features: [N, D] optional per-Gaussian feature vector, or None.
        labels: [N] int64 optional per-Gaussian semantic class, or None.
    """

    means: torch.Tensor
    log_scales: torch.Tensor
    quats: torch.Tensor
    opacity_logits: torch.Tensor
    colors: torch.Tensor
    features: torch.Tensor | None = None
    labels: torch.Tensor | None = None

    def __post_init__(self) -> None:
        n = _check("means", self.means, (3,), None)
        _check("log_scales", self.log_scales, (3,), n)
        _check("quats", self.quats, (4,), n)
        _check("opacity_logits", self.opacity_logits, (), n)
        _check("colors", self.colors, (3,), n)
        if self.features is not None:
            if self.features.dim() != 2 or self.features.shape[0] != n:
                raise ValueError(f"features: expected shape [{n}, D], got {list(self.features.shape)}")
        if self.labels is not None:
            _check("labels", self.labels, (), n)
            if self.labels.dtype != torch.int64:
                raise ValueError(f"labels: expected dtype torch.int64, got {self.labels.dtype}")
        for name in ("log_scales", "quats", "opacity_logits", "colors", "features", "labels"):
            tensor = getattr(self, name)
            if tensor is not None and tensor.device != self.means.device:
                raise ValueError(f"{name}: on {tensor.device}, but means is on {self.means.device}")

    # ------------------------------------------------------------------------------------ derived
    @property
    def num_gaussians(self) -> int:
        """N."""
        return int(self.means.shape[0])

    @property
    def device(self) -> torch.device:
        """The device every tensor lives on."""
        return self.means.device

    @property
    def scales(self) -> torch.Tensor:
        """[N, 3] standard deviations along the local axes, metres."""
        return self.log_scales.exp()

    @property
    def opacities(self) -> torch.Tensor:
        """[N] peak opacity in (0, 1)."""
        return torch.sigmoid(self.opacity_logits)

    @property
    def unit_quats(self) -> torch.Tensor:
        """[N, 4] wxyz, normalised (a zero quaternion becomes the identity)."""
        norm = self.quats.norm(dim=-1, keepdim=True)
        identity = torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=self.quats.dtype, device=self.device)
        return torch.where(norm > 0, self.quats / norm.clamp_min(1e-30), identity)

    def first_non_finite(self) -> tuple[str, int] | None:
        """(quantity, Gaussian index) of the first NaN or infinite value, or None when all are finite
        (one NaN Gaussian turns every pixel it touches NaN, and a render black)."""
        for name in ("means", "log_scales", "quats", "opacity_logits", "colors", "features"):
            tensor = getattr(self, name)
            if tensor is None or tensor.numel() == 0:
                continue
            bad = ~torch.isfinite(tensor.detach().reshape(len(tensor), -1)).all(dim=1)
            if bool(bad.any()):
                return name, int(torch.nonzero(bad)[0, 0])
        return None

    def is_isotropic(self, *, rtol: float = 1e-6) -> bool:
        """Whether every Gaussian has three equal scales (then its rotation is irrelevant)."""
        if self.num_gaussians == 0:
            return True
        spread = self.log_scales.max(dim=1).values - self.log_scales.min(dim=1).values
        return bool((spread <= rtol).all())

    def to(self, device: torch.device | str) -> "GaussianSplats":
        """The same splats on `device`."""
        move = lambda t: None if t is None else t.to(device)  # noqa: E731
        return GaussianSplats(move(self.means), move(self.log_scales), move(self.quats), move(self.opacity_logits),
                              move(self.colors), move(self.features), move(self.labels))

    # -------------------------------------------------------------------------------- conversions
    @classmethod
    def from_map(cls, gaussian_map) -> "GaussianSplats":
        """The splats of a `GaussianMap`: radius r becomes scales (r, r, r), rotation the identity.

        Args:
            gaussian_map: a `neds_slam.slam.map.gaussian_map.GaussianMap` (or anything with its properties `means`,
                `log_radii`, `opacity_logits`, `colors`, `features`, `labels`).
        """
        means = gaussian_map.means.detach().float()
        n = means.shape[0]
        quats = torch.zeros((n, 4), dtype=torch.float32, device=means.device)
        quats[:, 0] = 1.0
        features = gaussian_map.features
        labels = gaussian_map.labels
        return cls(means=means.clone(),
                   log_scales=gaussian_map.log_radii.detach().float().reshape(n, 1).expand(n, 3).clone(),
                   quats=quats,
                   opacity_logits=gaussian_map.opacity_logits.detach().float().clone(),
                   colors=gaussian_map.colors.detach().float().clone(),
                   features=None if features is None else features.detach().float().clone(),
                   labels=None if labels is None else labels.detach().clone())

    def to_map(self, device: torch.device | str | None = None):
        """A `GaussianMap` holding these splats; they must be isotropic (`is_isotropic()`).

        Raises:
            ExportError: the splats are anisotropic; an isotropic map cannot hold them without loss.
        """
        from neds_slam.slam.map.gaussian_map import GaussianMap

        if not self.is_isotropic():
            raise ExportError("GaussianSplats.to_map: the splats are anisotropic (unequal scales); "
                              "GaussianMap is isotropic. Render them as splats instead.")
        splats = self if device is None else self.to(device)
        return GaussianMap.from_tensors(splats.means, splats.log_scales[:, 0].exp(), splats.opacities,
                                        splats.colors, features=splats.features, labels=splats.labels)


def as_splats(map_or_splats) -> GaussianSplats:
    """`map_or_splats` itself if it is a `GaussianSplats`, else `GaussianSplats.from_map(map_or_splats)`."""
    if isinstance(map_or_splats, GaussianSplats):
        return map_or_splats
    if not hasattr(map_or_splats, "log_radii"):
        raise TypeError(f"map_or_splats: expected a GaussianMap or GaussianSplats, got {type(map_or_splats).__name__}")
    return GaussianSplats.from_map(map_or_splats)


def _check(name: str, tensor: torch.Tensor, row_shape: tuple[int, ...], rows: int | None) -> int:
    if not isinstance(tensor, torch.Tensor):
        raise ValueError(f"{name}: expected a torch.Tensor, got {type(tensor).__name__}")
    if tensor.dim() != 1 + len(row_shape) or tuple(tensor.shape[1:]) != row_shape or (
            rows is not None and tensor.shape[0] != rows):
        expected = [rows if rows is not None else "N", *row_shape]
        raise ValueError(f"{name}: expected shape {expected}, got {list(tensor.shape)}")
    return int(tensor.shape[0])
