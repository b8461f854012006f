"""The sweep spec: which datasets and which configurations, read from YAML and checked line by line.

    datasets:
      - name: room0                    # optional; default the folder's name
        path: ../data/Replica/room0    # relative to this file
        type: replica                  # optional dataset.type; frames "A:B:S" and downscale optional too
      - name: room_synthetic
        synthetic: {frames: 45, width: 240, height: 180, seed: 0}   # the built-in room, made on demand
    configs:
      - name: base
        config: synthetic              # a preset name or a YAML file (relative to this file)
        overrides:                     # dotted keys, or nested mappings
          tracking.iterations: 40
      - name: theta
        config: synthetic
        grid:                          # one configuration per combination of these values
          pruning.views.theta_deg: [5, 10, 15, 20]
    overrides:                         # optional: applied to every configuration first
      run.progress: false

Every error names the spec file and line (SpecError), before anything runs.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from neds_slam.configs import SlamConfig
from neds_slam.common.errors import UserError, brief
from neds_slam.common.keys import close_match, unknown_key
from neds_slam.sweeps.yaml_lines import LinedDocument, YamlSyntaxError, load_lined

TOP_LEVEL_KEYS = ("description", "datasets", "configs", "overrides")
DATASET_KEYS = ("name", "path", "synthetic", "type", "frames", "downscale")
SYNTHETIC_KEYS = ("frames", "width", "height", "seed", "kinect", "depth_noise_m", "hole_fraction")
CONFIG_KEYS = ("name", "config", "overrides", "grid")
#: The most runs (configurations x datasets) one sweep may have: each is a run folder and a line of the
#: summary, and a grid of 10^6 configurations was expanded (and every config built) before anything ran.
MAX_RUNS = 10_000


class SpecError(UserError, ValueError):
    """A sweep spec that cannot run; the message starts with '<spec file>:<line>:'."""


@dataclass(frozen=True)
class DatasetEntry:
    """One dataset of the sweep.

    Attributes:
        name: its name in run folders and tables (unique in the spec).
        path: the dataset folder; for a synthetic entry, None until the sweep makes it.
        synthetic: arguments of datasets.synthetic.write_synthetic_scene, or None for a folder on disk.
        dataset_overrides: the `dataset` section's keys this entry sets (type, start/stop/stride, downscale).
        line: the spec line of the entry.
    """

    name: str
    path: Path | None
    synthetic: dict | None
    dataset_overrides: dict
    line: int | None


@dataclass(frozen=True)
class ConfigEntry:
    """One configuration of the sweep (a grid entry expands into one per combination).

    Attributes:
        name: its name in run folders and tables (unique in the spec).
        config: the preset name or YAML file the overrides apply to, or None for the dataset layout's preset.
        overrides: dotted key -> value, applied in order over the spec's shared overrides.
        lines: dotted key -> the spec line that set it (for errors).
        line: the spec line of the entry.
    """

    name: str
    config: str | None
    overrides: dict[str, Any]
    lines: dict[str, int | None]
    line: int | None


@dataclass(frozen=True)
class SweepSpec:
    source: Path
    description: str
    datasets: tuple[DatasetEntry, ...]
    configs: tuple[ConfigEntry, ...]


def slug(name: str) -> str:
    """A file-system name for a dataset or configuration name (stable: the same name, the same slug)."""
    text = re.sub(r"[^A-Za-z0-9.=+-]+", "_", name).strip("_.")
    return text or "unnamed"


def read_spec(path: Path) -> SweepSpec:
    """Reads and checks the spec at `path`: keys, dataset paths, the existence of every overridden config
    key. Values are checked when the configs are built (plan.py), also naming the line."""
    path = Path(path)
    if not path.is_file():
        raise SpecError(f"{path}: sweep spec not found")
    try:
        document = load_lined(path)
    except YamlSyntaxError as error:
        raise SpecError(str(error)) from None
    root = document.data
    if not isinstance(root, dict):
        raise SpecError(f"{path}: expected a mapping with 'datasets' and 'configs' at the top level")
    _check_keys(document, (), root, TOP_LEVEL_KEYS)
    shared, shared_lines = _overrides(document, ("overrides",), root.get("overrides") or {})
    datasets = tuple(_dataset(document, index, entry) for index, entry in enumerate(_list(document, root, "datasets")))
    configs: list[ConfigEntry] = []
    for index, entry in enumerate(_list(document, root, "configs")):
        configs += _configs(document, index, entry, shared, shared_lines, runs_before=len(configs) * len(datasets),
                            datasets=len(datasets))
    configs = tuple(configs)
    for kind, entries in (("datasets", datasets), ("configs", configs)):
        _check_unique(document, kind, entries)
    return SweepSpec(path, str(root.get("description") or ""), datasets, configs)


def _fail(document: LinedDocument, where: tuple, message: str) -> typing.NoReturn:
    raise SpecError(f"{document.where(where)}: {message}")


def _check_keys(document: LinedDocument, where: tuple, mapping: dict, known: tuple[str, ...]) -> None:
    for key in mapping:
        if key not in known:
            _fail(document, where + (key,), unknown_key(key, known, known_at=" here"))


def _list(document: LinedDocument, root: dict, key: str) -> list:
    value = root.get(key)
    if not isinstance(value, list) or not value:
        _fail(document, (key,), f"'{key}' must be a non-empty list")
    return value


def _check_unique(document: LinedDocument, kind: str, entries) -> None:
    seen: dict[str, Any] = {}
    for entry in entries:
        key = slug(entry.name)
        if key in seen:
            raise SpecError(f"{document.source}:{entry.line}: {kind[:-1]} name {entry.name!r} is used twice "
                            f"(also at line {seen[key].line}); names must differ (as file names)")
        seen[key] = entry


def _dataset(document: LinedDocument, index: int, entry: Any) -> DatasetEntry:
    where = ("datasets", index)
    if not isinstance(entry, dict):
        _fail(document, where, "a dataset is a mapping with 'path' or 'synthetic'")
    _check_keys(document, where, entry, DATASET_KEYS)
    if ("path" in entry) == ("synthetic" in entry):
        _fail(document, where, "a dataset needs exactly one of 'path' (a folder) or 'synthetic' (the built-in room)")
    overrides: dict[str, Any] = {}
    if "type" in entry:
        overrides["type"] = entry["type"]
    if "frames" in entry:
        overrides.update(_frames(document, where + ("frames",), entry["frames"]))
    if "downscale" in entry:
        if isinstance(entry["downscale"], bool) or not isinstance(entry["downscale"], (int, float)) \
                or not entry["downscale"] >= 1 or not math.isfinite(entry["downscale"]):
            _fail(document, where + ("downscale",), f"downscale: expected a number >= 1, got {brief(entry['downscale'])}")
        overrides["downscale"] = float(entry["downscale"])
    line = document.line_of(where)
    if "path" in entry:
        if not str(entry["path"] or "").strip():  # it meant the spec's own folder
            _fail(document, where + ("path",), "path: empty; give the dataset's folder")
        folder = Path(str(entry["path"])).expanduser()
        if not folder.is_absolute():
            folder = (document.source.parent / folder).resolve()
        if not folder.is_dir():
            _fail(document, where + ("path",), f"dataset folder not found: {folder}")
        return DatasetEntry(str(entry.get("name") or folder.name), folder, None, overrides, line)
    synthetic = entry["synthetic"] or {}
    if not isinstance(synthetic, dict):
        _fail(document, where + ("synthetic",), "synthetic: expected a mapping of write_synthetic_scene arguments")
    _check_keys(document, where + ("synthetic",), synthetic, SYNTHETIC_KEYS)
    synthetic = _check_synthetic(document, where + ("synthetic",), synthetic)
    name = str(entry.get("name") or f"synthetic_{synthetic.get('seed', 0)}")
    return DatasetEntry(name, None, dict(synthetic), overrides, line)


def _check_synthetic(document: LinedDocument, where: tuple, synthetic: dict) -> dict:
    """Types and ranges of a synthetic entry's arguments, each error at its own line (they used to fail
    when the sweep wrote the scene, as a traceback); returns them with whole numbers written 1e3 as ints."""
    from neds_slam.datasets.synthetic import check_scene_arguments

    synthetic = {key: int(value) if key in ("frames", "width", "height", "seed") and isinstance(value, float)
                 and value.is_integer() and abs(value) <= 2**53 else value for key, value in synthetic.items()}
    for key, value in synthetic.items():
        at = where + (key,)
        if key == "kinect":
            if not isinstance(value, bool):
                _fail(document, at, f"synthetic.kinect: expected true or false, got {brief(value)}")
            continue
        integer = key in ("frames", "width", "height", "seed")
        if isinstance(value, bool) or not isinstance(value, int if integer else (int, float)):
            _fail(document, at, f"synthetic.{key}: expected {'an integer' if integer else 'a number'}, got {brief(value)}")
        try:
            check_scene_arguments({key: f"synthetic.{key}"}, **{key: value})
        except UserError as error:
            _fail(document, at, str(error))
    if isinstance(synthetic.get("width"), int) and isinstance(synthetic.get("height"), int):
        try:
            check_scene_arguments({"width": "synthetic.width", "height": "synthetic.height"},
                                  width=synthetic["width"], height=synthetic["height"])
        except UserError as error:
            _fail(document, where + ("width",), str(error))
    return synthetic


def _frames(document: LinedDocument, where: tuple, value: Any) -> dict:
    parts = str(value).split(":")
    try:
        numbers = [int(p) if p.strip() else None for p in parts]
    except ValueError:
        _fail(document, where, f"frames: expected 'start:stop:stride', got {value!r}")
    if len(numbers) > 3:
        _fail(document, where, f"frames: expected 'start:stop:stride', got {value!r}")
    return {k: v for k, v in zip(("start", "stop", "stride"), numbers) if v is not None}


def _overrides(document: LinedDocument, where: tuple, value: Any) -> tuple[dict[str, Any], dict[str, int | None]]:
    """Dotted key -> value (nested mappings flattened), and each key's line; every key must exist."""
    if not isinstance(value, dict):
        _fail(document, where, "overrides: expected a mapping of config keys to values")
    flat: dict[str, Any] = {}
    lines: dict[str, int | None] = {}

    def walk(mapping: dict, prefix: str, at: tuple) -> None:
        for key, item in mapping.items():
            dotted = f"{prefix}{key}"
            if isinstance(item, dict) and not _is_leaf(dotted):
                walk(item, dotted + ".", at + (key,))
                continue
            _check_config_key(document, at + (key,), dotted)
            flat[dotted] = item
            lines[dotted] = document.line_of(at + (key,))

    walk(value, "", where)
    return flat, lines


def _configs(document: LinedDocument, index: int, entry: Any, shared: dict, shared_lines: dict, *,
             runs_before: int = 0, datasets: int = 1) -> list[ConfigEntry]:
    """The configurations of one entry (a grid's, counted before they are made: `MAX_RUNS` in all)."""
    where = ("configs", index)
    if not isinstance(entry, dict) or "name" not in entry:
        _fail(document, where, "a configuration is a mapping with a 'name'")
    _check_keys(document, where, entry, CONFIG_KEYS)
    config = entry.get("config")
    if config is not None and (not isinstance(config, str) or not config.strip()):  # '' meant the layout's preset
        _fail(document, where + ("config",), f"config: expected a preset name or a YAML file, got {config!r}")
    if isinstance(config, str) and ("/" in config or config.endswith((".yaml", ".yml"))):
        file = Path(config).expanduser()
        file = file if file.is_absolute() else (document.source.parent / file).resolve()
        if not file.is_file():
            _fail(document, where + ("config",), f"config file not found: {file}")
        config = str(file)
    own, own_lines = _overrides(document, where + ("overrides",), entry.get("overrides") or {})
    grid = entry.get("grid") or {}
    if not isinstance(grid, dict):
        _fail(document, where + ("grid",), "grid: expected a mapping of config keys to lists of values")
    for key, values in grid.items():
        _check_config_key(document, where + ("grid", key), key)
        if not isinstance(values, list) or not values:
            _fail(document, where + ("grid", key), f"grid: {key}: expected a non-empty list of values")
    line = document.line_of(where)
    count = math.prod(len(values) for values in grid.values())
    if runs_before + count * datasets > MAX_RUNS:
        what = f"its grid makes {count} configurations" if grid else "this configuration"
        _fail(document, where + (("grid",) if grid else ()),
              f"{what} x {datasets} dataset(s) {'bring' if runs_before else 'make'} the sweep to "
              f"{runs_before + count * datasets} runs, over the limit of {MAX_RUNS}; split it into several sweeps")
    base_overrides = {**shared, **own}
    base_lines = {**shared_lines, **own_lines}
    if not grid:
        return [ConfigEntry(str(entry["name"]), config, base_overrides, base_lines, line)]
    keys = list(grid)
    expanded = []
    for values in itertools.product(*(grid[key] for key in keys)):
        label = ",".join(f"{key.rsplit('.', 1)[-1]}={value}" for key, value in zip(keys, values))
        overrides = {**base_overrides, **dict(zip(keys, values))}
        lines = {**base_lines, **{key: document.line_of(where + ("grid", key)) for key in keys}}
        expanded.append(ConfigEntry(f"{entry['name']} {label}", config, overrides, lines, line))
    return expanded


def _dataclass_of(annotation: Any):
    """The dataclass inside an annotation (Optional[X] included), or None."""
    if dataclasses.is_dataclass(annotation):
        return annotation
    for option in typing.get_args(annotation):
        if dataclasses.is_dataclass(option):
            return option
    return None


def _resolve(dotted: str):
    """The annotation of a dotted SlamConfig key, or None when no such key exists."""
    cls: Any = SlamConfig
    annotation: Any = None
    for part in dotted.split("."):
        cls = _dataclass_of(annotation) if annotation is not None else cls
        if cls is None:
            return None
        names = {f.name for f in dataclasses.fields(cls) if f.init}
        if part not in names:
            return None
        annotation = typing.get_type_hints(cls)[part]
    return annotation


def _is_leaf(dotted: str) -> bool:
    """True when `dotted` names a value, not a section (a section's mapping is walked key by key)."""
    annotation = _resolve(dotted)
    return annotation is None or _dataclass_of(annotation) is None


def _check_config_key(document: LinedDocument, where: tuple, dotted: str) -> None:
    if _resolve(dotted) is None:
        known = _known_at(dotted)
        match = close_match(dotted.rsplit(".", 1)[-1], known)
        hint = f"did you mean {match!r}? " if match else ""
        _fail(document, where, f"unknown config key {dotted!r}" + (f" ({hint}known there: {', '.join(known)})" if known else ""))
    if _dataclass_of(_resolve(dotted)) is not None:
        _fail(document, where, f"{dotted!r} is a section; override its keys ({dotted}.KEY: value)")


def _known_at(dotted: str) -> list[str]:
    """The keys known at the deepest existing section of `dotted` (for the error message)."""
    parts = dotted.split(".")
    for depth in range(len(parts) - 1, -1, -1):
        prefix = ".".join(parts[:depth])
        cls = SlamConfig if not prefix else _dataclass_of(_resolve(prefix) or type(None))
        if cls is not None:
            return sorted(f.name for f in dataclasses.fields(cls) if f.init)
    return []


def nested(overrides: dict[str, Any]) -> dict:
    """Dotted key -> value as the nested mapping load_config takes."""
    tree: dict = {}
    for dotted, value in overrides.items():
        node = tree
        *sections, last = dotted.split(".")
        for section in sections:
            node = node.setdefault(section, {})
        node[last] = value
    return tree
