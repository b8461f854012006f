"""The runs of a sweep: every (configuration, dataset) pair with its resolved config and run folder."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from neds_slam.configs import ConfigError, SlamConfig, load_config
from neds_slam.datasets.errors import DatasetError
from neds_slam.sweeps.spec import ConfigEntry, DatasetEntry, SpecError, SweepSpec, nested, slug

#: Presets used when a configuration names none, by the dataset's layout (as `neds-slam run` picks them).
DEFAULT_PRESETS = {"synthetic": "synthetic", "replica": "replica", "tum": "tum", "scannet": "scannet", "own": "replica"}
DATASETS_FOLDER = "datasets"
"""Where a sweep makes its synthetic datasets, under its output folder."""


@dataclass(frozen=True)
class SweepRun:
    """One run of the sweep.

    Attributes:
        name: '<configuration>/<dataset>' as the progress lines and tables show it (stable across restarts).
        config_name: the configuration's name.
        dataset: the dataset entry (its `path` resolved).
        config: the fully resolved config of the run.
        folder: its run folder, <out>/<configuration slug>/<dataset slug>.
        config_line: the spec line of its configuration.
    """

    name: str
    config_name: str
    dataset: DatasetEntry
    config: SlamConfig
    folder: Path
    config_line: int | None = None


def dataset_folder(entry: DatasetEntry, out: Path) -> Path:
    """The folder of a dataset entry: its path, or for a synthetic one where the sweep makes it."""
    return entry.path if entry.path is not None else out / DATASETS_FOLDER / slug(entry.name)


def plan_runs(spec: SweepSpec, out: Path) -> list[SweepRun]:
    """Every run of the spec, configs resolved (a bad value is a SpecError naming its spec line)."""
    runs = []
    for config_entry in spec.configs:
        for dataset in spec.datasets:
            config = _resolve(spec, config_entry, dataset)
            folder = out / slug(config_entry.name) / slug(dataset.name)
            located = DatasetEntry(dataset.name, dataset_folder(dataset, out), dataset.synthetic,
                                   dataset.dataset_overrides, dataset.line)
            runs.append(SweepRun(f"{config_entry.name}/{dataset.name}", config_entry.name, located, config, folder,
                                 config_entry.line))
    return runs


def _preset_for(dataset: DatasetEntry) -> str:
    if dataset.synthetic is not None:
        return "synthetic"
    layout = dataset.dataset_overrides.get("type")
    if layout in (None, "auto"):
        from neds_slam import datasets

        layout = datasets.detect_layout(dataset.path)
    return DEFAULT_PRESETS.get(layout, "replica")


def _resolve(spec: SweepSpec, entry: ConfigEntry, dataset: DatasetEntry) -> SlamConfig:
    overrides = nested(entry.overrides)
    dataset_section = {**overrides.get("dataset", {}), **dataset.dataset_overrides}
    if dataset_section:
        overrides["dataset"] = dataset_section
    overrides.setdefault("run", {}).setdefault("progress", False)  # one line per run instead (progress.py)
    overrides.setdefault("name", entry.name)
    base = entry.config or _preset_for(dataset)
    try:
        return load_config(base, overrides=overrides)
    except (ConfigError, DatasetError) as error:  # the dataset section checks itself (DatasetConfig)
        message = str(error).removeprefix(f"{base}: ")  # the spec line is what the user edits
        line = _line_for(message, entry) or (dataset.line if _names_dataset_key(message, dataset) else entry.line)
        raise SpecError(f"{spec.source}:{line}: configuration {entry.name!r} on dataset {dataset.name!r}: "
                        f"{message}") from None


def _names_dataset_key(message: str, dataset: DatasetEntry) -> bool:
    """Whether the error is about a `dataset.` key the dataset entry sets (type, frames, downscale)."""
    return any(f"dataset.{key}" in message for key in dataset.dataset_overrides)


def _line_for(message: str, entry: ConfigEntry) -> int | None:
    """The line of the override the config error is about: the longest dotted key the message names."""
    named = [key for key in entry.overrides if re.search(rf"(^|[\s'\"]){re.escape(key)}([\s'\":]|$)", message)]
    return entry.lines.get(max(named, key=len)) if named else None
