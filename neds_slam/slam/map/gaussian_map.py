"""The Gaussian map: isotropic Gaussians grown and shrunk in place, with their Adam state riding along.

Storage is one tensor per per-Gaussian quantity with `capacity >= num_gaussians` rows; the map is the first
`num_gaussians` rows. Adding beyond the capacity doubles it; removing compacts the kept rows to the front.
Each trainable quantity has its Adam moments (and every Gaussian its own Adam step count, so a newly added
Gaussian starts with fresh bias correction) stored as extra rows of the same storage, so adds and removes
move the optimiser state with the Gaussians without any bookkeeping elsewhere.

Parametrisation (the map's trainable quantities):
    means           [N, 3]  world frame, metres
    log_radii       [N]     log of the isotropic standard deviation in metres
    opacity_logits  [N]     logit of the opacity
    colors          [N, 3]  linear RGB, kept in [0, 1] by the optimiser step
    features        [N, D]  optional per-Gaussian feature vector (semantic codes), D = feature_dim
Not trained: labels [N] int64, an optional per-Gaussian semantic class; anchors [N] int64, optionally the
frame index of the keyframe whose frame created the Gaussian (-1 unknown), so that a loop closure can move
each Gaussian with the keyframe it was seen from.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Mapping

import torch

from neds_slam.common import files
from neds_slam.slam.map.adam import adam_rows_step

TRAINABLE = ("means", "log_radii", "opacity_logits", "colors", "features")
_FORMAT_VERSION = 1
#: Rows stored as int64, not the parameters' float dtype.
_INTEGER_ROWS = ("labels", "anchors")
_MIN_CAPACITY = 1024


@dataclass(frozen=True)
class RenderTensors:
    """The map in the renderer's terms (first N rows): what `wsplat.render` takes.

    Attributes:
        means: [N, 3] world frame, metres.
        radii: [N] isotropic standard deviation, metres.
        opacities: [N] in (0, 1).
        colors: [N, 3].
        features: [N, D] or None.
    """

    means: torch.Tensor
    radii: torch.Tensor
    opacities: torch.Tensor
    colors: torch.Tensor
    features: torch.Tensor | None


class GaussianMap:
    """A growable set of isotropic Gaussians with per-row Adam state.

    Args:
        feature_dim: size D of the per-Gaussian feature vector; 0 for none.
        with_labels: whether the map carries a per-Gaussian semantic label.
        with_anchors: whether the map records each Gaussian's anchor keyframe (`anchors`; loop closure).
        device: where the storage lives.
        dtype: floating dtype of the parameters.
        capacity: initial number of storage rows.
        feature_range: (lo, hi) the optimiser keeps every feature in (semantic codes in [0, 1]), or None.
    """

    def __init__(self, feature_dim: int = 0, *, with_labels: bool = False, device: torch.device | str = "cpu",
                 dtype: torch.dtype = torch.float32, capacity: int = _MIN_CAPACITY,
                 feature_range: tuple[float, float] | None = None, with_anchors: bool = False):
        if feature_dim < 0:
            raise ValueError(f"feature_dim: must be >= 0, got {feature_dim}")
        if feature_range is not None and not feature_range[0] < feature_range[1]:
            raise ValueError(f"feature_range: expected (lo, hi) with lo < hi, got {feature_range}")
        self._feature_dim = int(feature_dim)
        self._feature_range = None if feature_range is None else (float(feature_range[0]), float(feature_range[1]))
        self._with_labels = bool(with_labels)
        self._with_anchors = bool(with_anchors)
        self._num = 0
        device = torch.device(device)
        self._store: dict[str, torch.Tensor] = {}
        for name, shape in self._row_shapes().items():
            row_dtype = torch.int64 if name in _INTEGER_ROWS else dtype
            self._store[name] = torch.zeros((max(capacity, 1), *shape), dtype=row_dtype, device=device)

    # ----------------------------------------------------------------------------------------- layout
    def _param_shapes(self) -> dict[str, tuple[int, ...]]:
        shapes = {"means": (3,), "log_radii": (), "opacity_logits": (), "colors": (3,)}
        if self._feature_dim > 0:
            shapes["features"] = (self._feature_dim,)
        return shapes

    def _row_shapes(self) -> dict[str, tuple[int, ...]]:
        shapes = dict(self._param_shapes())
        for name, shape in self._param_shapes().items():
            shapes[f"exp_avg/{name}"] = shape
            shapes[f"exp_avg_sq/{name}"] = shape
        shapes["adam_step"] = ()
        if self._with_labels:
            shapes["labels"] = ()
        if self._with_anchors:
            shapes["anchors"] = ()
        return shapes

    @property
    def param_names(self) -> tuple[str, ...]:
        """Names of the trainable quantities present in this map."""
        return tuple(self._param_shapes())

    # ------------------------------------------------------------------------------------- properties
    @property
    def num_gaussians(self) -> int:
        return self._num

    def __len__(self) -> int:
        return self._num

    @property
    def capacity(self) -> int:
        return self._store["means"].shape[0]

    @property
    def feature_dim(self) -> int:
        return self._feature_dim

    @property
    def feature_range(self) -> tuple[float, float] | None:
        """The (lo, hi) the optimiser clamps features to, or None."""
        return self._feature_range

    @property
    def device(self) -> torch.device:
        return self._store["means"].device

    @property
    def dtype(self) -> torch.dtype:
        return self._store["means"].dtype

    @property
    def means(self) -> torch.Tensor:
        """[N, 3] world-frame centres in metres (a view of the storage)."""
        return self._store["means"][: self._num]

    @property
    def log_radii(self) -> torch.Tensor:
        """[N] log of the isotropic standard deviation in metres."""
        return self._store["log_radii"][: self._num]

    @property
    def opacity_logits(self) -> torch.Tensor:
        """[N] opacity logits."""
        return self._store["opacity_logits"][: self._num]

    @property
    def colors(self) -> torch.Tensor:
        """[N, 3] RGB colors."""
        return self._store["colors"][: self._num]

    @property
    def features(self) -> torch.Tensor | None:
        """[N, D] feature vectors, or None when feature_dim == 0."""
        return self._store["features"][: self._num] if self._feature_dim > 0 else None

    @property
    def labels(self) -> torch.Tensor | None:
        """[N] int64 semantic class per Gaussian, or None when the map has no labels."""
        return self._store["labels"][: self._num] if self._with_labels else None

    @property
    def anchors(self) -> torch.Tensor | None:
        """[N] int64 frame index of the keyframe whose frame created each Gaussian (-1 unknown), or None
        when the map records no anchors."""
        return self._store["anchors"][: self._num] if self._with_anchors else None

    @property
    def radii(self) -> torch.Tensor:
        """[N] isotropic standard deviation in metres (exp of log_radii)."""
        return self.log_radii.exp()

    @property
    def opacities(self) -> torch.Tensor:
        """[N] opacities in (0, 1) (sigmoid of opacity_logits)."""
        return torch.sigmoid(self.opacity_logits)

    def size_mb(self) -> float:
        """Size of the map's parameters and labels (first N rows, optimiser state and anchors excluded) in MB
        (1e6 bytes)."""
        names = list(self._param_shapes()) + (["labels"] if self._with_labels else [])
        total = sum(self._store[n][: self._num].numel() * self._store[n].element_size() for n in names)
        return total / 1e6

    # ------------------------------------------------------------------------------------ for renders
    def render_tensors(self, *, detach: bool = True) -> RenderTensors:
        """The map as the renderer takes it; detached (no gradient to the map) unless `detach=False`."""
        means, log_radii, logits, colors, feats = self.means, self.log_radii, self.opacity_logits, self.colors, self.features
        if detach:
            means, log_radii, logits, colors = means.detach(), log_radii.detach(), logits.detach(), colors.detach()
            feats = feats.detach() if feats is not None else None
        return RenderTensors(means, log_radii.exp(), torch.sigmoid(logits), colors, feats)

    def leaf_parameters(self) -> dict[str, torch.Tensor]:
        """Leaf tensors sharing memory with the first N storage rows, with requires_grad set.

        Build the render from them (see `render_from_parameters`), backpropagate, then hand their `.grad`
        to `adam_step`. Valid until the map is next resized.
        """
        return {name: self._store[name][: self._num].detach().requires_grad_(True) for name in self.param_names}

    @staticmethod
    def render_from_parameters(params: Mapping[str, torch.Tensor]) -> RenderTensors:
        """The renderer's tensors (radii, opacities activated) from `leaf_parameters()` output."""
        return RenderTensors(params["means"], params["log_radii"].exp(), torch.sigmoid(params["opacity_logits"]),
                             params["colors"], params.get("features"))

    # -------------------------------------------------------------------------------------- optimiser
    @torch.no_grad()
    def adam_step(self, grads: Mapping[str, torch.Tensor | None], lrs: Mapping[str, float], *,
                  betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-15) -> None:
        """One Adam step on the first N rows, in place, with per-Gaussian step counts.

        Args:
            grads: gradient per trainable name (shape of that quantity's [N, ...] rows); None or a missing
                name leaves that quantity unchanged.
            lrs: learning rate per trainable name; a missing name or 0 leaves that quantity unchanged.
            betas: Adam's moment decay rates.
            eps: Adam's denominator epsilon (3DGS/SplaTAM use 1e-15).
        """
        n = self._num
        if n == 0:
            return
        step = self._store["adam_step"][:n]
        clamps = {"colors": (0.0, 1.0), "features": self._feature_range}
        for name in self.param_names:
            grad, lr = grads.get(name), float(lrs.get(name, 0.0))
            if grad is None or lr == 0.0:
                continue
            if grad.shape != self._store[name][:n].shape:
                raise ValueError(f"grads[{name!r}]: expected shape {list(self._store[name][:n].shape)}, got {list(grad.shape)}")
            # One kernel per quantity (neds_slam.slam.map.adam): the torch form was ~12 small operations each.
            adam_rows_step(self._store[name][:n], self._store[f"exp_avg/{name}"][:n], self._store[f"exp_avg_sq/{name}"][:n],
                           step, grad.contiguous(), lr=lr, betas=betas, eps=eps,
                           clamp=clamps.get(name))
        step += 1.0

    def reset_optimizer(self) -> None:
        """Zero every row's Adam moments and step count, as a fresh torch.optim.Adam would start (SplaTAM
        makes a new optimiser for every mapping call)."""
        for name in self.param_names:
            self._store[f"exp_avg/{name}"][: self._num].zero_()
            self._store[f"exp_avg_sq/{name}"][: self._num].zero_()
        self._store["adam_step"][: self._num].zero_()

    @torch.no_grad()
    def reset_moments(self, name: str, mask: torch.Tensor) -> None:
        """Zero the Adam moments of quantity `name` on the rows where `mask` ([N] bool) is True: rows moved by
        hand (a loop closure moving means) whose old moments point along the old frame."""
        if name not in self.param_names:
            raise ValueError(f"name: expected one of {list(self.param_names)}, got {name!r}")
        if mask.shape != (self._num,) or mask.dtype != torch.bool:
            raise ValueError(f"mask: expected bool [{self._num}], got {mask.dtype} {list(mask.shape)}")
        self._store[f"exp_avg/{name}"][: self._num][mask] = 0
        self._store[f"exp_avg_sq/{name}"][: self._num][mask] = 0

    # ------------------------------------------------------------------------------------- add/remove
    def _reserve(self, rows: int) -> None:
        if rows <= self.capacity:
            return
        capacity = max(2 * self.capacity, rows, _MIN_CAPACITY)
        for name, old in self._store.items():
            new = torch.zeros((capacity, *old.shape[1:]), dtype=old.dtype, device=old.device)
            new[: self._num] = old[: self._num]
            self._store[name] = new

    def append(self, means: torch.Tensor, radii: torch.Tensor, opacities: torch.Tensor, colors: torch.Tensor,
               features: torch.Tensor | None = None, labels: torch.Tensor | None = None,
               anchors: torch.Tensor | None = None) -> None:
        """Add M Gaussians (fresh Adam state) after the existing ones.

        Args:
            means: [M, 3] world frame, metres.
            radii: [M] isotropic standard deviation, metres (> 0).
            opacities: [M] in (0, 1).
            colors: [M, 3] RGB.
            features: [M, D]; zeros when None and the map has features. Must be None when D == 0.
            labels: [M] int64; -1 (unknown) when None and the map has labels.
            anchors: [M] int64 anchor keyframe frame indices; -1 (unknown) when None and the map has anchors.
        """
        m = _check_rows("means", means, (3,))
        _check_rows("radii", radii, (), m)
        _check_rows("opacities", opacities, (), m)
        _check_rows("colors", colors, (3,), m)
        if features is not None:
            if self._feature_dim == 0:
                raise ValueError("features: this map has feature_dim 0")
            _check_rows("features", features, (self._feature_dim,), m)
        if labels is not None:
            if not self._with_labels:
                raise ValueError("labels: this map carries no labels")
            _check_rows("labels", labels, (), m)
        if anchors is not None:
            if not self._with_anchors:
                raise ValueError("anchors: this map records no anchors")
            _check_rows("anchors", anchors, (), m)
        if m == 0:
            return
        self._reserve(self._num + m)
        start, stop = self._num, self._num + m
        eps = 1e-6
        values = {
            "means": means,
            "log_radii": torch.log(radii.clamp_min(1e-12)),
            "opacity_logits": torch.logit(opacities.clamp(eps, 1.0 - eps)),
            "colors": colors,
        }
        if self._feature_dim > 0:
            values["features"] = features if features is not None else torch.zeros((m, self._feature_dim))
        if self._with_labels:
            values["labels"] = labels if labels is not None else torch.full((m,), -1, dtype=torch.int64)
        if self._with_anchors:
            values["anchors"] = anchors if anchors is not None else torch.full((m,), -1, dtype=torch.int64)
        for name, rows in self._store.items():
            if name in values:
                rows[start:stop] = values[name].detach().to(device=rows.device, dtype=rows.dtype)
            else:
                rows[start:stop] = 0
        self._num = stop

    @torch.no_grad()
    def remove_all_but(self, mask: torch.Tensor) -> int:
        """Remove every Gaussian but those where `mask` ([N] bool) is True, compacting storage and Adam state
        in place.

        Returns:
            The number of Gaussians removed, as `remove` returns. (Reads the kept count from the device once.)
        """
        if mask.shape != (self._num,) or mask.dtype != torch.bool:
            raise ValueError(f"mask: expected bool [{self._num}], got {mask.dtype} {list(mask.shape)}")
        index = torch.nonzero(mask.to(self.device), as_tuple=True)[0]
        kept = int(index.numel())
        for rows in self._store.values():
            rows[:kept] = rows[: self._num].index_select(0, index)
        removed, self._num = self._num - kept, kept
        return removed

    def remove(self, mask: torch.Tensor) -> int:
        """Remove the Gaussians where `mask` ([N] bool) is True; returns how many were removed."""
        return self.remove_all_but(~mask)

    # -------------------------------------------------------------------------------- construct / io
    @classmethod
    def from_tensors(cls, means: torch.Tensor, radii: torch.Tensor, opacities: torch.Tensor, colors: torch.Tensor,
                     features: torch.Tensor | None = None, labels: torch.Tensor | None = None) -> "GaussianMap":
        """A map holding exactly these Gaussians, on their device (shapes as in `append`)."""
        feature_dim = 0 if features is None else int(features.shape[-1]) if features.dim() == 2 else -1
        if feature_dim < 0:
            raise ValueError(f"features: expected shape [N, D], got {list(features.shape)}")
        n = int(means.shape[0]) if means.dim() == 2 else 0
        gmap = cls(feature_dim, with_labels=labels is not None, device=means.device,
                   dtype=means.dtype if means.is_floating_point() else torch.float32, capacity=max(n, 1))
        gmap.append(means, radii, opacities, colors, features, labels)
        return gmap

    def state_dict(self, *, include_optimizer: bool = False) -> dict:
        """The first N rows of every quantity (and of the Adam state when asked), as CPU tensors. A map
        without anchors writes exactly the keys it wrote before anchors existed."""
        names = list(self._param_shapes()) + (["labels"] if self._with_labels else [])
        names += ["anchors"] if self._with_anchors else []
        if include_optimizer:
            names = list(self._store)
        state = {"format_version": _FORMAT_VERSION, "feature_dim": self._feature_dim, "with_labels": self._with_labels,
                 "feature_range": None if self._feature_range is None else list(self._feature_range),
                 "num_gaussians": self._num, "tensors": {n: self._store[n][: self._num].detach().cpu() for n in names}}
        if self._with_anchors:
            state["with_anchors"] = True
        return state

    @classmethod
    def from_state_dict(cls, state: dict, device: torch.device | str | None = None) -> "GaussianMap":
        """Rebuild a map from `state_dict()` output; Adam state restored when present, else fresh."""
        if state.get("format_version") != _FORMAT_VERSION:
            raise ValueError(f"unsupported GaussianMap format_version {state.get('format_version')!r}")
        tensors = state["tensors"]
        n = int(state["num_gaussians"])
        if n < 0 or not isinstance(tensors, Mapping):
            raise ValueError(f"num_gaussians: {n} and tensors of type {type(tensors).__name__}: not a map's state")
        device = torch.device(device) if device is not None else torch.device("cpu")
        feature_range = state.get("feature_range")
        layout = dict(feature_range=None if feature_range is None else tuple(feature_range),
                      with_labels=bool(state["with_labels"]), with_anchors=bool(state.get("with_anchors", False)))
        # Every row's shape is checked (on a one-row map of the same layout) before anything is allocated or
        # copied: a file of the wrong shapes (hand-made, or another tool's) is a ValueError naming the
        # tensor, not a broadcasting RuntimeError, nor a huge allocation for a wrong num_gaussians.
        feature_dim = int(state["feature_dim"])
        features = tensors.get("features")
        if feature_dim and not (isinstance(features, torch.Tensor) and features.dim() == 2
                                and features.shape[1] == feature_dim):
            got = list(features.shape) if isinstance(features, torch.Tensor) else "none"
            raise ValueError(f"tensors['features']: expected shape [{n}, {feature_dim}] (feature_dim), got {got}")
        shapes = cls(feature_dim, capacity=1, **layout)  # now no wider than the file's own features
        required = set(shapes._param_shapes()) | ({"labels"} if shapes._with_labels else set())
        missing = sorted(required - set(tensors))
        if missing:
            raise ValueError(f"tensors: no {', '.join(map(repr, missing))} (a map of {n} Gaussians has them)")
        for name, rows in shapes._store.items():
            tensor = tensors.get(name)
            if tensor is None:
                continue
            if not isinstance(tensor, torch.Tensor) or tuple(tensor.shape) != (n, *rows.shape[1:]):
                got = list(tensor.shape) if isinstance(tensor, torch.Tensor) else type(tensor).__name__
                raise ValueError(f"tensors[{name!r}]: expected shape {[n, *rows.shape[1:]]}, got {got}")
        # A state written before anchors existed (or by a map without them) loads as a map without them.
        gmap = cls(int(state["feature_dim"]), device=device, dtype=_float_dtype_of(tensors.get("means")),
                   capacity=max(n, 1), **layout)
        for name, rows in gmap._store.items():
            if name in tensors:
                rows[:n] = tensors[name].to(device=device, dtype=rows.dtype)
        gmap._num = n
        return gmap

    def save(self, path: str | os.PathLike, *, include_optimizer: bool = False) -> None:
        """Write the map to a `.pt` file atomically (temporary file, then rename)."""
        files.torch_save(path, self.state_dict(include_optimizer=include_optimizer))

    @classmethod
    def load(cls, path: str | os.PathLike, device: torch.device | str | None = None) -> "GaussianMap":
        """Read a map written by `save` onto `device` (CPU when None)."""
        state = torch.load(path, map_location="cpu", weights_only=True)
        return cls.from_state_dict(state, device)

    def __repr__(self) -> str:
        return (f"GaussianMap(num_gaussians={self._num}, capacity={self.capacity}, feature_dim={self._feature_dim}, "
                f"labels={self._with_labels}, device={self.device})")


def _float_dtype_of(tensor) -> torch.dtype:
    """The dtype a loaded map keeps: its means' when they are floats, else float32."""
    return tensor.dtype if isinstance(tensor, torch.Tensor) and tensor.is_floating_point() else torch.float32


def _check_rows(name: str, tensor: torch.Tensor, row_shape: tuple[int, ...], rows: int | None = None) -> int:
    if not isinstance(tensor, torch.Tensor):
        raise ValueError(f"{name}: expected a torch.Tensor, got {type(tensor).__name__}")
    if tensor.dim() != 1 + len(row_shape) or tuple(tensor.shape[1:]) != row_shape or (rows is not None and tensor.shape[0] != rows):
        expected = [rows if rows is not None else "N", *row_shape]
        raise ValueError(f"{name}: expected shape {expected}, got {list(tensor.shape)}")
    return int(tensor.shape[0])
