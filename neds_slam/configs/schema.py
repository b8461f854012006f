"""The SLAM configuration as a tree of frozen dataclasses; each part of the system receives its own node.

Defaults are SplaTAM's Replica settings where the NEDS-SLAM paper is silent; the presets in this folder
(`replica.yaml`, ...) state every value the paper gives. Nothing mutates a config at run time.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from neds_slam.datasets import DatasetConfig


class DepthErrorMode(enum.Enum):
    """How densification's depth-error threshold T_d is read."""

    #: T_d = threshold x the median absolute depth error over valid pixels (SplaTAM's rule).
    MEDIAN_MULTIPLE = "median_multiple"
    #: T_d = threshold, in metres.
    ABSOLUTE = "absolute"


@dataclass(frozen=True)
class MapConfig:
    """The Gaussian map and its initialisation from the first frame."""

    #: Size D of the optional per-Gaussian feature vector (SCFF's semantic codes); 0 for none.
    feature_dim: int = 0
    #: Keep a per-Gaussian semantic label.
    with_labels: bool = False
    #: One Gaussian per `init_pixel_stride`-th pixel (both axes) of the first frame's valid depth.
    init_pixel_stride: int = 1
    #: Opacity of a new Gaussian.
    initial_opacity: float = 0.5
    #: New radius = radius_scale x depth / focal (one pixel's footprint at that depth).
    radius_scale: float = 1.0


@dataclass(frozen=True)
class TrackingConfig:
    """Per-frame pose optimisation against the fixed map."""

    iterations: int = 40
    #: Adam learning rate of the (unnormalised) quaternion of camera_from_world.
    lr_rotation: float = 0.0004
    #: Adam learning rate of the translation of camera_from_world (metres).
    lr_translation: float = 0.002
    #: The learning rates decay geometrically to this fraction of themselves over the iterations
    #: (coarse steps to reach the pose, fine steps to settle on it); 1 keeps them constant.
    lr_final_fraction: float = 1.0
    #: Pixels count in the loss where silhouette > this and depth is valid (the mask M of Eq. 10).
    silhouette_threshold: float = 0.99
    color_weight: float = 0.5
    depth_weight: float = 1.0
    #: Compare depth / silhouette (the blend's mean depth) with the measured depth instead of the raw sum
    #: z w (Eq. 3). Under the mask the two differ by < 1 - silhouette_threshold relative, but that bias is
    #: systematic (the map looks nearer than it is) and pulls the camera forward by about (1 - alpha) z.
    normalise_depth: bool = True
    #: Use the constant-velocity motion model for the initial pose (otherwise the previous pose).
    constant_velocity: bool = True
    #: A result further than this from the motion-model pose (metres) counts as divergence.
    divergence_translation_m: float = 0.25
    #: ... or rotated further than this from it (degrees).
    divergence_rotation_deg: float = 25.0
    #: Read the loss back to the host every this many iterations (progress only; 0 = only at the end).
    log_every: int = 0


@dataclass(frozen=True)
class LearningRates:
    """Adam learning rates of the map's quantities during mapping."""

    means: float = 0.0001
    log_radii: float = 0.001
    opacity_logits: float = 0.05
    colors: float = 0.0025
    features: float = 0.0025

    def as_dict(self) -> dict[str, float]:
        return {"means": self.means, "log_radii": self.log_radii, "opacity_logits": self.opacity_logits,
                "colors": self.colors, "features": self.features}


@dataclass(frozen=True)
class MappingConfig:
    """Map optimisation over the keyframe window."""

    iterations: int = 60
    #: Map every this many frames (the first frame is always mapped).
    every: int = 1
    lr: LearningRates = field(default_factory=LearningRates)
    #: lambda_c: weight of the color term.
    color_weight: float = 0.5
    #: lambda_d: weight of the depth L1 term.
    depth_weight: float = 1.0
    #: lambda: color term = lambda L1 + (1 - lambda)(1 - SSIM).
    ssim_lambda: float = 0.8
    #: Prune (see PruningConfig) every this many mapping iterations and after the last one; 0 = only after.
    prune_every: int = 0
    #: Iterations for the first frame's map (a better first map steadies the early tracking); 0 = `iterations`.
    first_frame_iterations: int = 0
    #: After the last frame, this many more iterations over all keyframes (poses fixed), as MonoGS's final
    #: refinement; 0 (the paper's system) skips it.
    final_iterations: int = 0


@dataclass(frozen=True)
class KeyframeConfig:
    """Keyframe selection and the overlap-based mapping window."""

    #: A keyframe every this many frames (the first frame is one).
    every: int = 5
    #: Frames in the mapping window: the current frame, the latest keyframe and the best-overlapping others.
    window_size: int = 24
    #: Keep the keyframes' images in GPU memory (16 bytes a pixel each: 5 GB for Replica's ~400 keyframes at
    #: 1200 x 680). By default they wait in pinned host memory (16.8 MB a keyframe at that size, torch's
    #: pinned allocator rounding 13 MB up to a power of two: ~6.7 GB of host RAM for 400) and only the mapping
    #: window's are copied over (asynchronous); on the CPU the two are the same.
    keep_on_device: bool = False
    #: Pixels of the current frame back-projected to score overlap.
    overlap_samples: int = 1600


@dataclass(frozen=True)
class DensifyConfig:
    """The paper's Eq. 5: new Gaussians where the silhouette is low or the render lies behind the surface."""

    #: T_s: pixels with silhouette below this get a Gaussian.
    silhouette_threshold: float = 0.5
    #: T_d, read according to `depth_error_mode`.
    depth_error_threshold: float = 50.0
    depth_error_mode: DepthErrorMode = DepthErrorMode.MEDIAN_MULTIPLE
    #: Only every `pixel_stride`-th pixel (both axes) is a candidate.
    pixel_stride: int = 1


@dataclass(frozen=True)
class PruningConfig:
    """Removal of Gaussians that no longer explain anything."""

    #: Remove Gaussians with opacity below this.
    min_opacity: float = 0.005
    #: Remove Gaussians with radius above this fraction of the scene radius (half the first frame's
    #: largest depth); 0 disables.
    max_radius_scene_fraction: float = 0.1


@dataclass(frozen=True)
class RunConfig:
    """Run-loop settings: checkpoints, evaluation, progress."""

    #: Write a checkpoint every this many keyframes (0 = never).
    checkpoint_every_keyframes: int = 5
    #: Evaluate PSNR/SSIM/depth L1 with the final map on every this-many-th frame.
    eval_stride: int = 1
    #: Frames shown in the render grid.
    grid_frames: int = 4
    progress: bool = True
    #: A local LPIPS (AlexNet) weights file; LPIPS is reported as null without one (nothing is downloaded).
    lpips_weights: str | None = None
    #: Random seed for the window's frame draws.
    seed: int = 0
    #: Before the loop, run a few tracking and mapping iterations on a tiny synthetic frame, so that
    #: kernel compilation and library start-up (seconds on a GPU) stay out of the per-iteration times;
    #: its duration is reported as warmup_seconds.
    warmup: bool = True


@dataclass(frozen=True)
class SlamConfig:
    """The root of the configuration tree."""

    name: str = "run"
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    map: MapConfig = field(default_factory=MapConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    mapping: MappingConfig = field(default_factory=MappingConfig)
    keyframes: KeyframeConfig = field(default_factory=KeyframeConfig)
    densify: DensifyConfig = field(default_factory=DensifyConfig)
    pruning: PruningConfig = field(default_factory=PruningConfig)
    run: RunConfig = field(default_factory=RunConfig)
