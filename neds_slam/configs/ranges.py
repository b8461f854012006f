"""The allowed range of every numeric config key, checked when a `SlamConfig` is built.

A value outside its range is a `ConfigError` naming the dotted key, the value and the range, before anything
runs: negative iterations would run and report nonsense timings, `every: 0` would divide by zero, a
threshold above 1 would silently disable what it gates. `tests/neds_slam/configs/test_configs.py` checks that
every int and float key of the schema has an entry here (the dataset section checks its own), and that
every int key is bounded above.

The upper bounds of counts are far beyond any real use, there to catch a typo or a pasted number before
it runs forever or allocates first (`tracking.iterations: 1e29` ran; a `feature_dim` of 10^9 asked for
terabytes): iterations at most 10^6 (a frame's tracking takes tens, a final refinement tens of thousands),
frame counts and strides in frames at most 10^7 (92 hours at 30 fps), pixel sizes at most 16384 (the
largest image side a command accepts), channel dimensions at most 4096, classes at most 65536 (what a
16-bit label image holds), keyframe counts at most 10^4, samples and matches at most 10^6, pyramid levels
at most 14 (16384 halved to one pixel).
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, Iterator

from neds_slam.configs.loader import ConfigError
from neds_slam.common.value_range import IMAGE_SIDE, NON_NEGATIVE, POSITIVE, SEED, UNIT, UNIT_POSITIVE, Range, out_of_range

#: Iterations of an optimisation (0: off).
ITERATIONS = Range(0, 1_000_000)
#: A number of frames, or a period in frames (at least 1).
FRAMES = Range(1, 10_000_000)
#: A size or stride in pixels (at least 1).
PIXELS = Range(1, IMAGE_SIDE.high)
#: Channels of a per-Gaussian or per-pixel vector.
CHANNELS = Range(0, 4096)
#: A number of keyframes (window, replay, views).
KEYFRAMES = Range(1, 10_000)
#: Samples, matches, flips: counts of things per frame.
SAMPLES = Range(1, 1_000_000)

RANGES: dict[str, Range] = {
    "map.feature_dim": CHANNELS,
    "map.init_pixel_stride": PIXELS,
    "map.initial_opacity": Range(0, 1, open_low=True, open_high=True),
    "map.radius_scale": POSITIVE,
    "map.depth_edge_threshold": NON_NEGATIVE,
    "tracking.iterations": ITERATIONS,
    "tracking.lr_rotation": NON_NEGATIVE,
    "tracking.lr_translation": NON_NEGATIVE,
    "tracking.lr_final_fraction": UNIT_POSITIVE,
    "tracking.silhouette_threshold": Range(0, 1, open_high=True),
    "tracking.color_weight": NON_NEGATIVE,
    "tracking.depth_weight": NON_NEGATIVE,
    "tracking.lr_exposure": NON_NEGATIVE,
    "tracking.divergence_translation_m": POSITIVE,
    "tracking.divergence_rotation_deg": Range(0, 180, open_low=True),
    "tracking.recovery_iterations": ITERATIONS,
    "tracking.log_every": ITERATIONS,
    "tracking.converge_window": ITERATIONS,
    "tracking.converge_fraction": UNIT,
    "tracking.coarse_iterations": ITERATIONS,
    # 1 would "downsample" to the frame itself: coarse_iterations > 0 with factor 1 is a mistake.
    "tracking.coarse_factor": Range(2, IMAGE_SIDE.high),
    "tracking.icp.levels": Range(0, 14),
    "tracking.icp.iterations": Range(1, ITERATIONS.high),
    "tracking.icp.max_distance_m": POSITIVE,
    "tracking.icp.max_normal_angle_deg": Range(0, 180, open_low=True),
    "tracking.icp.huber_m": POSITIVE,
    "tracking.icp.edge_fraction": POSITIVE,
    "tracking.icp.alpha_threshold": Range(0, 1, open_high=True),
    "tracking.icp.damping": NON_NEGATIVE,
    "tracking.icp.min_inlier_fraction": UNIT,
    "mapping.iterations": ITERATIONS,
    "mapping.every": FRAMES,
    "mapping.lr.means": NON_NEGATIVE,
    "mapping.lr.log_radii": NON_NEGATIVE,
    "mapping.lr.opacity_logits": NON_NEGATIVE,
    "mapping.lr.colors": NON_NEGATIVE,
    "mapping.lr.features": NON_NEGATIVE,
    "mapping.color_weight": NON_NEGATIVE,
    "mapping.depth_weight": NON_NEGATIVE,
    "mapping.ssim_lambda": UNIT,
    "mapping.prune_every": Range(0, FRAMES.high),
    "mapping.first_frame_iterations": ITERATIONS,
    "mapping.final_iterations": ITERATIONS,
    "mapping.poses.lr_rotation": NON_NEGATIVE,
    "mapping.poses.lr_translation": NON_NEGATIVE,
    "keyframes.every": FRAMES,
    "keyframes.min_overlap": UNIT,
    "keyframes.max_gap": FRAMES,
    "loops.min_separation": FRAMES,
    "loops.min_matches": SAMPLES,
    "loops.candidates": KEYFRAMES,
    "loops.min_inlier_fraction": UNIT,
    "loops.max_rms_m": POSITIVE,
    "loops.max_correction_m": POSITIVE,
    "loops.odometry_sigma_rotation": POSITIVE,
    "loops.odometry_sigma_translation": POSITIVE,
    "loops.loop_sigma_rotation": POSITIVE,
    "loops.loop_sigma_translation": POSITIVE,
    "keyframes.window_size": KEYFRAMES,
    "keyframes.overlap_samples": SAMPLES,
    "densify.silhouette_threshold": UNIT,
    "densify.depth_error_threshold": NON_NEGATIVE,
    "densify.pixel_stride": PIXELS,
    "pruning.min_opacity": Range(0, 1, open_high=True),
    "pruning.max_radius_scene_fraction": NON_NEGATIVE,
    "pruning.views.theta_deg": Range(0, 90, open_low=True, open_high=True),
    "pruning.views.keyframes": KEYFRAMES,
    "pruning.views.visible_weight": UNIT_POSITIVE,
    "pruning.views.hidden_fraction": UNIT_POSITIVE,
    "pruning.views.frame_margin": Range(0, 0.5, open_high=True),
    "pruning.views.fade_to": Range(0, 1, open_high=True),
    "semantics.code_dim": Range(1, CHANNELS.high),
    "semantics.loss_weight": NON_NEGATIVE,
    "semantics.scff_iterations": ITERATIONS,
    "semantics.scff_lr": NON_NEGATIVE,
    "semantics.codec_lr": NON_NEGATIVE,
    "semantics.label_smoothing": Range(0, 1, open_high=True),
    "semantics.code_penalty": NON_NEGATIVE,
    "semantics.scff_crop_px": PIXELS,
    "semantics.decoder_lr": NON_NEGATIVE,
    "semantics.replay_keyframes": Range(0, KEYFRAMES.high),
    "semantics.decoder_hidden": Range(1, CHANNELS.high),
    "semantics.num_classes": Range(2, 65536),
    "semantics.sim_patch_px": PIXELS,
    "semantics.noisy.seed": SEED,
    "semantics.noisy.object_flip_probability": UNIT,
    "semantics.noisy.region_flips": Range(0, SAMPLES.high),
    "semantics.noisy.region_radius_fraction": UNIT,
    "semantics.noisy.boundary_px": NON_NEGATIVE,
    "run.checkpoint_every_keyframes": Range(0, FRAMES.high),
    "run.eval_stride": FRAMES,
    "run.grid_frames": Range(1, 1000),
    "run.seed": SEED,
}

#: Sections that check their own values where they are built (with messages naming their dotted keys).
SELF_CHECKED = ("dataset.",)


def numeric_fields(config: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """(dotted key, value) of every int and float field (optional ones included) under a config dataclass."""
    hints = typing.get_type_hints(type(config))
    for field in dataclasses.fields(config):
        value = getattr(config, field.name)
        key = f"{prefix}{field.name}"
        if dataclasses.is_dataclass(value):
            yield from numeric_fields(value, key + ".")
        elif _is_numeric(hints[field.name]):
            yield key, value


def _is_numeric(annotation: Any) -> bool:
    options = typing.get_args(annotation) or (annotation,)
    return any(option in (int, float) for option in options)


def check_ranges(config: Any) -> None:
    """Raise a ConfigError for the first numeric key of `config` (a SlamConfig) outside its range."""
    for key, value in numeric_fields(config):
        if value is None or key.startswith(SELF_CHECKED):
            continue
        problem = out_of_range(key, value, RANGES[key]) if key in RANGES else None
        if problem:
            raise ConfigError(problem)
