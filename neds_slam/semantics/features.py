"""The 2D inputs of SCFF: the semantic feature map F_df and the spatial feature F_ds of each frame.

Semantic features come at their own grid ([C, h, w]: DINOv2's 14-pixel patches, a file's array, the
simulation's patches); the SCFF network brings them to the frame. Spatial features are per pixel,
[1, H, W] in [0, 1] (relative inverse depth: near is 1).

Sources (config `semantics.features` / `semantics.spatial`):
- `dinov2`: DINOv2 through transformers from local files (pretrained.py); frames resized to a multiple of 14.
- `files`: `<root>/features/<frame index>.npy`, float16/32 [h, w, C], any grid, one C for the sequence.
- `sim`: the synthetic room's simulated features (SimulatedFeatures; a simulation, said wherever used).
- `depth_anything`: Depth Anything V2 through transformers from local files; its relative depth.
- `sensor`: the sensor depth as relative inverse depth, holes filled, normalised per frame.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Protocol

import numpy as np
import torch
import torch.nn.functional as F

from neds_slam.configs import FeatureSource, SemanticsConfig, SpatialSource
from neds_slam.datasets.base import Frame
from neds_slam.datasets.errors import DatasetError
from neds_slam.datasets.files import require_file
from neds_slam.datasets.image_io import read_labels, resize_nearest
from neds_slam.semantics.frame_files import PerFrameFiles
from neds_slam.semantics.pretrained import load_pretrained
from neds_slam.common.text_files import parse_json

#: ImageNet statistics, which both DINOv2 and Depth Anything were trained with.
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
PATCH = 14

#: The simulation's parameters (docs/semantics.md): instances of one class share a class vector and
#: differ by INSTANCE_SPREAD of an own one; VIEW_CHANGE scales a smooth change with the viewing direction;
#: PATCH_NOISE is per-patch, per-frame noise; all per channel, class vectors ~ N(0, 1).
SIM_CHANNELS = 384
SIM_INSTANCE_SPREAD = 0.6
SIM_VIEW_CHANGE = 0.3
SIM_PATCH_NOISE = 0.5


class SemanticFeatureSource(Protocol):
    channels: int
    simulated: bool

    def features(self, frame: Frame, color: torch.Tensor) -> torch.Tensor:
        """float32 [C, h, w] on color's device, for the frame (color [H, W, 3] in [0, 1])."""
        ...


class SpatialFeatureSource(Protocol):
    def spatial(self, frame: Frame, color: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        """float32 [1, H, W] in [0, 1] on depth's device (relative inverse depth)."""
        ...


def _imagenet_input(color: torch.Tensor, dtype: torch.dtype) -> tuple[torch.Tensor, int, int]:
    """color [H, W, 3] -> normalised [1, 3, 14 gh, 14 gw] at the nearest multiple of 14, and (gh, gw)."""
    height, width = color.shape[:2]
    gh, gw = max(1, round(height / PATCH)), max(1, round(width / PATCH))
    x = color.permute(2, 0, 1)[None].float()
    x = F.interpolate(x, size=(gh * PATCH, gw * PATCH), mode="bilinear", align_corners=False)
    mean = torch.tensor(IMAGENET_MEAN, device=x.device).view(1, 3, 1, 1)
    std = torch.tensor(IMAGENET_STD, device=x.device).view(1, 3, 1, 1)
    return ((x - mean) / std).to(dtype), gh, gw


class Dinov2Features:
    """DINOv2 patch features (last hidden state without the class and register tokens)."""

    simulated = False

    def __init__(self, reference: str, device: torch.device):
        self.model = load_pretrained("dinov2", reference, key="semantics.dinov2_model", device=device)
        self.channels = int(self.model.config.hidden_size)
        self._skip = 1 + int(getattr(self.model.config, "num_register_tokens", 0) or 0)

    @torch.no_grad()
    def features(self, frame: Frame, color: torch.Tensor) -> torch.Tensor:
        dtype = next(self.model.parameters()).dtype
        x, gh, gw = _imagenet_input(color, dtype)
        tokens = self.model(pixel_values=x).last_hidden_state[0, self._skip:]
        if tokens.shape[0] != gh * gw:
            raise RuntimeError(f"semantics.dinov2_model: expected {gh * gw} patch tokens, got {tokens.shape[0]}")
        return tokens.float().T.reshape(self.channels, gh, gw).contiguous()


class FileFeatures:
    """Precomputed features `<root>/features/<frame index>.npy`, [h, w, C] float16 or float32."""

    simulated = False

    def __init__(self, dataset):
        self.files = PerFrameFiles(Path(dataset.root) / "features", (".npy",), "one [h, w, C] .npy per frame",
                                   dataset.source_indices)
        first = self.files.path(dataset.source_indices[0])
        self.channels = self._shape(first)[2]

    def check_files(self, dataset) -> None:
        """Read every frame's .npy header (shape and dtype, memory-mapped: no data is loaded) before the run:
        a broken file or one of another channel count stops it before its first frame."""
        for index in dataset.source_indices:
            path = self.files.path(index)
            channels = self._shape(path)[2]
            if channels != self.channels:
                raise DatasetError(path, f"features have {channels} channels, the sequence's first has {self.channels}")

    @staticmethod
    def _shape(path: Path) -> tuple[int, int, int]:
        try:
            array = np.load(path, mmap_mode="r", allow_pickle=False)
        except (ValueError, OSError, EOFError) as error:  # EOFError: an empty file
            raise DatasetError(path, f"not a .npy array ({error or 'empty file'})") from None
        if array.ndim != 3 or array.dtype not in (np.float16, np.float32):
            raise DatasetError(path, f"features must be float16/float32 [h, w, C], got {array.dtype} {list(array.shape)}")
        return tuple(int(s) for s in array.shape)

    def features(self, frame: Frame, color: torch.Tensor) -> torch.Tensor:
        path = self.files.path(frame.index)
        if self._shape(path)[2] != self.channels:
            raise DatasetError(path, f"features have {self._shape(path)[2]} channels, the sequence's first has {self.channels}")
        array = np.load(path, allow_pickle=False).astype(np.float32)
        if not np.isfinite(array).all():
            raise DatasetError(path, "features hold NaN or infinite values")
        return torch.from_numpy(array).to(color.device).permute(2, 0, 1).contiguous()


class SimulatedFeatures:
    """DINOv2-like features simulated from the synthetic room's instance maps (a simulation).

    Each object instance i of class k has an embedding e_i = c_k + SIM_INSTANCE_SPREAD n_i (c_k, n_i ~ N(0, 1)
    per channel, seeded by the scene's seed): view-consistent and correlated within a class. A patch of
    `patch_px` pixels gets the mean embedding of its pixels, plus a view-dependent change
    SIM_VIEW_CHANGE B_i d (d the camera's viewing direction in the world, B_i a seeded [C, 3] matrix per
    instance), plus SIM_PATCH_NOISE per-patch noise seeded by the frame index.
    """

    simulated = True

    def __init__(self, dataset, patch_px: int):
        root = Path(dataset.root)
        from neds_slam.datasets.synthetic import SIM_FEATURES_FILE, SIM_FEATURES_MODEL

        spec_path = require_file(root / SIM_FEATURES_FILE, "the simulated features' parameters, written by neds-slam synth")
        try:
            spec = parse_json(spec_path.read_text())
            instance_classes = {int(k): int(v) for k, v in spec["instance_classes"].items()}
            seed = int(spec["seed"])
        except (ValueError, KeyError, TypeError, AttributeError):
            raise DatasetError(spec_path, "expected {'model', 'seed', 'instance_classes'}; rewrite it with neds-slam synth") from None
        if spec.get("model") != SIM_FEATURES_MODEL:
            raise DatasetError(spec_path, f"model {spec.get('model')!r} is not {SIM_FEATURES_MODEL!r}; rewrite the scene")
        if patch_px < 1:
            raise ValueError(f"semantics.sim_patch_px: must be >= 1, got {patch_px}")
        self.instances = PerFrameFiles(root / "instance", (".png",), "instance id images", dataset.source_indices)
        self.patch_px = patch_px
        self.channels = SIM_CHANNELS
        self._seed = seed
        count = max(instance_classes) + 1
        rng = np.random.default_rng([seed, 0x5EED])
        class_vectors = rng.normal(size=(max(instance_classes.values()) + 1, SIM_CHANNELS))
        own = rng.normal(size=(count, SIM_CHANNELS))
        self._embeddings = np.zeros((count, SIM_CHANNELS), np.float32)
        for instance, class_id in instance_classes.items():
            self._embeddings[instance] = class_vectors[class_id] + SIM_INSTANCE_SPREAD * own[instance]
        self._view_matrices = (SIM_VIEW_CHANGE * rng.normal(size=(count, SIM_CHANNELS, 3))).astype(np.float32)

    def features(self, frame: Frame, color: torch.Tensor) -> torch.Tensor:
        path = self.instances.path(frame.index)
        instances = read_labels(path)
        if instances.shape != (frame.height, frame.width):
            instances = resize_nearest(instances, frame.width, frame.height)
        if instances.max(initial=0) >= len(self._embeddings):
            raise DatasetError(path, f"instance id {int(instances.max())} is not in the scene's {len(self._embeddings) - 1}")
        p = self.patch_px
        gh, gw = math.ceil(frame.height / p), math.ceil(frame.width / p)
        rows = np.arange(frame.height)[:, None] // p
        cols = np.arange(frame.width)[None, :] // p
        patch = (rows * gw + cols).reshape(-1)
        count = len(self._embeddings)
        histogram = np.bincount(patch * count + instances.reshape(-1), minlength=gh * gw * count)
        fractions = histogram.reshape(gh * gw, count).astype(np.float32)
        fractions /= np.maximum(fractions.sum(axis=1, keepdims=True), 1.0)
        embeddings = self._embeddings
        if frame.world_from_camera is not None:
            direction = np.asarray(frame.world_from_camera, np.float32)[:3, 2]
            embeddings = embeddings + self._view_matrices @ direction
        noise = np.random.default_rng([self._seed, frame.index, 1]).normal(size=(gh * gw, SIM_CHANNELS))
        patches = fractions @ embeddings + SIM_PATCH_NOISE * noise.astype(np.float32)
        return torch.from_numpy(patches.T.reshape(SIM_CHANNELS, gh, gw).copy()).to(color.device)


class DepthAnythingSpatial:
    """Depth Anything's relative (inverse) depth, resized to the frame and min-max normalised."""

    def __init__(self, reference: str, device: torch.device):
        self.model = load_pretrained("depth_anything", reference, key="semantics.depth_anything_model", device=device)

    @torch.no_grad()
    def spatial(self, frame: Frame, color: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        dtype = next(self.model.parameters()).dtype
        x, _, _ = _imagenet_input(color, dtype)
        relative = self.model(pixel_values=x).predicted_depth.float()
        relative = F.interpolate(relative[:, None], size=depth.shape, mode="bilinear", align_corners=False)[0]
        return _normalise(relative)


class SensorSpatial:
    """The sensor's depth as relative inverse depth (what Depth Anything predicts), holes filled by a
    normalised blur of the valid neighbours, min-max normalised per frame."""

    def spatial(self, frame: Frame, color: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        valid = (depth > 0).float()
        inverse = torch.where(depth > 0, 1.0 / depth.clamp_min(1e-6), torch.zeros_like(depth))
        filled = inverse
        if bool((valid < 1).any()):
            weights, values = valid[None, None], inverse[None, None]
            kernel = torch.ones(1, 1, 9, 9, device=depth.device)
            for _ in range(4):  # a few widening passes reach holes up to ~30 px across
                blurred_w = F.conv2d(weights, kernel, padding=4)
                blurred_v = F.conv2d(values, kernel, padding=4)
                fill = blurred_v / blurred_w.clamp_min(1e-6)
                values = torch.where(weights > 0, values, fill)
                weights = torch.where(weights > 0, weights, (blurred_w > 0).float())
            filled = values[0, 0]
        return _normalise(filled[None])


def _normalise(x: torch.Tensor) -> torch.Tensor:
    """Min-max to [0, 1]; a flat map (range below 1e-6: nothing to tell apart) becomes all zeros."""
    lo, hi = x.amin(), x.amax()
    if float(hi - lo) < 1e-6:
        return torch.zeros_like(x)
    return ((x - lo) / (hi - lo)).contiguous()


def make_feature_source(config: SemanticsConfig, dataset, device: torch.device) -> SemanticFeatureSource | None:
    """The semantic feature source `config.features` names (None for `none`)."""
    if config.features is FeatureSource.DINOV2:
        return Dinov2Features(config.dinov2_model, device)
    if config.features is FeatureSource.FILES:
        return FileFeatures(dataset)
    if config.features is FeatureSource.SIM:
        return SimulatedFeatures(dataset, config.sim_patch_px)
    return None


def make_spatial_source(config: SemanticsConfig, device: torch.device) -> SpatialFeatureSource | None:
    """The spatial feature source `config.spatial` names (None for `none`)."""
    if config.spatial is SpatialSource.DEPTH_ANYTHING:
        return DepthAnythingSpatial(config.depth_anything_model, device)
    if config.spatial is SpatialSource.SENSOR:
        return SensorSpatial()
    return None
