"""SLAM configuration: the dataclass schema, YAML presets with `base:` inheritance, loading and saving."""

from __future__ import annotations

from pathlib import Path

from neds_slam.configs.loader import ConfigError, dump_yaml, from_tree, load_yaml_tree, merge_trees, preset_names, to_tree
from neds_slam.configs.schema import (DensifyConfig, DepthErrorMode, IcpConfig, KeyframeConfig, KeyframeMode, LearningRates,
                                      LoopClosureConfig, MapConfig, MappingConfig, PruningConfig, WindowPosesConfig, RunConfig, SlamConfig, TrackingConfig,
                                      CodeBookLayout, CodeDecoderKind, FeatureSource, LabelReadout, NoisyHeadConfig, SemanticHead,
                                      SemanticMappingLoss, SemanticRepresentation,
                                      SemanticsConfig, SpatialSource, ViewPruningConfig, ViewPruningMethod,
                                      VirtualViews)


def load_config(name_or_path: str | Path = "replica", *, overrides: dict | None = None) -> SlamConfig:
    """The SlamConfig of a preset name (see `preset_names()`) or a YAML file, with optional overrides on top.

    Args:
        name_or_path: a preset name ("synthetic", "replica", "tum", "scannet") or a path to a YAML file,
            which may itself start from a preset with `base: NAME`.
        overrides: a nested mapping merged over the file's values (same checks).

    Raises:
        ConfigError: an unknown key, a value of the wrong type, a missing file; the message names the key's
            dotted path.
    """
    tree = load_yaml_tree(name_or_path)
    if overrides:
        tree = merge_trees(tree, overrides)
    return from_tree(SlamConfig, tree, source=str(name_or_path))


__all__ = ["CodeBookLayout", "CodeDecoderKind", "LabelReadout", "SemanticMappingLoss", "ViewPruningConfig", "ViewPruningMethod", "VirtualViews", "FeatureSource", "NoisyHeadConfig", "SemanticHead", "SemanticRepresentation", "SemanticsConfig",
           "SpatialSource", "ConfigError", "DensifyConfig", "DepthErrorMode", "IcpConfig", "KeyframeConfig", "KeyframeMode",
           "LearningRates", "LoopClosureConfig", "MapConfig", "WindowPosesConfig",
           "MappingConfig", "PruningConfig", "RunConfig", "SlamConfig", "TrackingConfig", "dump_yaml", "from_tree",
           "load_config", "preset_names", "to_tree"]
