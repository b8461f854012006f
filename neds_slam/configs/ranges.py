"""The allowed range of every numeric config key, checked when a `SlamConfig` is built.

A value outside its range is a `ConfigError` naming the dotted key, the value and the range, before anything
runs: negative iterations would run and report nonsense timings, `every: 0` would divide by zero, a
threshold above 1 would silently disable what it gates. `tests/neds_slam/configs/test_configs.py` checks that
every int and float key of the schema has an entry here (the dataset section checks its own).
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, Iterator

from neds_slam.configs.loader import ConfigError
from neds_slam.common.value_range import AT_LEAST_ONE, COUNT, NON_NEGATIVE, POSITIVE, SEED, UNIT, UNIT_POSITIVE, Range, out_of_range

RANGES: dict[str, Range] = {
    "map.feature_dim": COUNT,
    "map.init_pixel_stride": AT_LEAST_ONE,
    "map.initial_opacity": Range(0, 1, open_low=True, open_high=True),
    "map.radius_scale": POSITIVE,
    "map.depth_edge_threshold": NON_NEGATIVE,
    "tracking.iterations": COUNT,
    "tracking.lr_rotation": NON_NEGATIVE,
    "tracking.lr_translation": NON_NEGATIVE,
    "tracking.lr_final_fraction": UNIT_POSITIVE,
    "tracking.silhouette_threshold": Range(0, 1, open_high=True),
    "tracking.color_weight": NON_NEGATIVE,
    "tracking.depth_weight": NON_NEGATIVE,
    "tracking.lr_exposure": NON_NEGATIVE,
    "tracking.divergence_translation_m": POSITIVE,
    "tracking.divergence_rotation_deg": Range(0, 180, open_low=True),
    "tracking.recovery_iterations": COUNT,
    "tracking.log_every": COUNT,
    "tracking.converge_window": COUNT,
    "tracking.converge_fraction": UNIT,
    "tracking.coarse_iterations": COUNT,
    # 1 would "downsample" to the frame itself: coarse_iterations > 0 with factor 1 is a mistake.
    "tracking.coarse_factor": Range(2, None),
    "tracking.icp.levels": COUNT,
    "tracking.icp.iterations": AT_LEAST_ONE,
    "tracking.icp.max_distance_m": POSITIVE,
    "tracking.icp.max_normal_angle_deg": Range(0, 180, open_low=True),
    "tracking.icp.huber_m": POSITIVE,
    "tracking.icp.edge_fraction": POSITIVE,
    "tracking.icp.alpha_threshold": Range(0, 1, open_high=True),
    "tracking.icp.damping": NON_NEGATIVE,
    "tracking.icp.min_inlier_fraction": UNIT,
    "mapping.iterations": COUNT,
    "mapping.every": AT_LEAST_ONE,
    "mapping.lr.means": NON_NEGATIVE,
    "mapping.lr.log_radii": NON_NEGATIVE,
    "mapping.lr.opacity_logits": NON_NEGATIVE,
    "mapping.lr.colors": NON_NEGATIVE,
    "mapping.lr.features": NON_NEGATIVE,
    "mapping.color_weight": NON_NEGATIVE,
    "mapping.depth_weight": NON_NEGATIVE,
    "mapping.ssim_lambda": UNIT,
    "mapping.prune_every": COUNT,
    "mapping.first_frame_iterations": COUNT,
    "mapping.final_iterations": COUNT,
    "mapping.poses.lr_rotation": NON_NEGATIVE,
    "mapping.poses.lr_translation": NON_NEGATIVE,
    "keyframes.every": AT_LEAST_ONE,
    "keyframes.min_overlap": UNIT,
    "keyframes.max_gap": AT_LEAST_ONE,
    "loops.min_separation": AT_LEAST_ONE,
    "loops.min_matches": AT_LEAST_ONE,
    "loops.candidates": AT_LEAST_ONE,
    "loops.min_inlier_fraction": UNIT,
    "loops.max_rms_m": POSITIVE,
    "loops.max_correction_m": POSITIVE,
    "loops.odometry_sigma_rotation": POSITIVE,
    "loops.odometry_sigma_translation": POSITIVE,
    "loops.loop_sigma_rotation": POSITIVE,
    "loops.loop_sigma_translation": POSITIVE,
    "keyframes.window_size": AT_LEAST_ONE,
    "keyframes.overlap_samples": AT_LEAST_ONE,
    "densify.silhouette_threshold": UNIT,
    "densify.depth_error_threshold": NON_NEGATIVE,
    "densify.pixel_stride": AT_LEAST_ONE,
    "pruning.min_opacity": Range(0, 1, open_high=True),
    "pruning.max_radius_scene_fraction": NON_NEGATIVE,
    "pruning.views.theta_deg": Range(0, 90, open_low=True, open_high=True),
    "pruning.views.keyframes": AT_LEAST_ONE,
    "pruning.views.visible_weight": UNIT_POSITIVE,
    "pruning.views.hidden_fraction": UNIT_POSITIVE,
    "pruning.views.frame_margin": Range(0, 0.5, open_high=True),
    "pruning.views.fade_to": Range(0, 1, open_high=True),
    "semantics.code_dim": AT_LEAST_ONE,
    "semantics.loss_weight": NON_NEGATIVE,
    "semantics.scff_iterations": COUNT,
    "semantics.scff_lr": NON_NEGATIVE,
    "semantics.codec_lr": NON_NEGATIVE,
    "semantics.label_smoothing": Range(0, 1, open_high=True),
    "semantics.code_penalty": NON_NEGATIVE,
    "semantics.scff_crop_px": AT_LEAST_ONE,
    "semantics.decoder_lr": NON_NEGATIVE,
    "semantics.replay_keyframes": COUNT,
    "semantics.decoder_hidden": AT_LEAST_ONE,
    "semantics.num_classes": Range(2),
    "semantics.sim_patch_px": AT_LEAST_ONE,
    "semantics.noisy.seed": SEED,
    "semantics.noisy.object_flip_probability": UNIT,
    "semantics.noisy.region_flips": COUNT,
    "semantics.noisy.region_radius_fraction": UNIT,
    "semantics.noisy.boundary_px": NON_NEGATIVE,
    "run.checkpoint_every_keyframes": COUNT,
    "run.eval_stride": AT_LEAST_ONE,
    "run.grid_frames": AT_LEAST_ONE,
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
