"""Loading configs from YAML presets with `base:` inheritance into typed frozen dataclasses, and saving them.

A YAML file is a nested mapping in the shape of a dataclass tree. `base: NAME_OR_PATH` (a preset name in
this folder, or a path relative to the file) names a file whose values this one overrides, key by key,
recursively. Unknown keys and values of the wrong type are errors that name the key's dotted path.
"""

from __future__ import annotations

import dataclasses
import enum
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

import yaml

from neds_slam.common.errors import UserError, brief, yaml_error_text
from neds_slam.common.keys import unknown_key
from neds_slam.common.safe_yaml import dump_yaml as dump_yaml_text, load_yaml
from neds_slam.common.text_files import read_text

PRESET_DIR = Path(__file__).resolve().parent
T = TypeVar("T")


class ConfigError(UserError, ValueError):
    """A config value or key that does not fit the schema; the message names the key's dotted path."""


def preset_names() -> list[str]:
    """Names of the YAML presets shipped in neds_slam/configs/."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.yaml"))


def resolve_config_path(name_or_path: str | Path, *, relative_to: Path | None = None) -> Path:
    """The file a preset name or a path refers to (a name without '/' or '.yaml' is a preset)."""
    text = str(name_or_path)
    if "/" not in text and not text.endswith((".yaml", ".yml")):
        path = PRESET_DIR / f"{text}.yaml"
        if not path.is_file():
            raise ConfigError(f"unknown config preset {text!r}; presets: {', '.join(preset_names())}")
        return path
    path = Path(text).expanduser()
    if not path.is_absolute() and relative_to is not None and not path.exists():
        path = relative_to / path
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    return path


#: The longest `base:` chain followed (a preset is two deep; a chain of 1000 files was a RecursionError).
MAX_BASE_CHAIN = 32


def load_yaml_tree(name_or_path: str | Path, *, _chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The merged mapping of a YAML config and its `base:` chain (the file's own values win)."""
    path = resolve_config_path(name_or_path, relative_to=_chain[-1].parent if _chain else None).resolve()
    if path in _chain:
        raise ConfigError(f"{path}: 'base:' cycle through {' -> '.join(str(p) for p in _chain + (path,))}")
    if len(_chain) >= MAX_BASE_CHAIN:
        raise ConfigError(f"{_chain[0]}: its 'base:' chain is longer than {MAX_BASE_CHAIN} files (at {path}); "
                          "a config builds on a preset, or on a few files of its own")
    try:
        data = load_yaml(read_text(path))
    except yaml.YAMLError as error:
        raise ConfigError(f"{path}: not valid YAML: {yaml_error_text(error)}") from None
    if data is None or data == {}:
        # Bare schema defaults are no preset's: an empty file would run a config nobody chose.
        raise ConfigError(f"{path}: empty; a config file starts from a preset (base: replica, tum, ...) and "
                          "sets the keys to change")
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    base = data.pop("base", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ConfigError(f"{path}: base: expected a preset name or a path, got {brief(base)}")
    try:
        base_tree = load_yaml_tree(base, _chain=_chain + (path,))
    except ConfigError as error:
        if str(error).startswith(("unknown config preset", "config file not found")):
            raise ConfigError(f"{path}: base: {error}") from None  # name the file that asked for it
        raise
    return merge_trees(base_tree, data)


def merge_trees(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """`base` with `override`'s values on top, merging nested mappings key by key."""
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = merge_trees(merged[key], value)
        else:
            merged[key] = value
    return merged


def from_tree(cls: type[T], data: Any, *, path: str = "", source: str = "") -> T:
    """Build dataclass `cls` from a nested mapping, checking keys and types.

    Args:
        cls: a (frozen) dataclass type whose fields may be nested dataclasses.
        data: the mapping (missing keys keep the dataclass defaults).
        path: dotted path of `data` in the whole tree (for error messages).
        source: the file the values came from (for error messages).

    Raises:
        ConfigError: naming the dotted path of an unknown key or of a value of the wrong type.
    """
    where = f"{source}: " if source else ""
    if not isinstance(data, dict):
        raise ConfigError(f"{where}{path or '<root>'}: expected a mapping, got {type(data).__name__} {brief(data)}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(where + unknown_key(unknown[0], names, shown=_join(path, unknown[0]),
                                              known_at=f" at {path or '<root>'}"))
    required = [f.name for f in dataclasses.fields(cls) if f.init and f.default is dataclasses.MISSING
                and f.default_factory is dataclasses.MISSING]
    missing = [name for name in required if name not in data]
    if missing:
        raise ConfigError(f"{where}{_join(path, missing[0])}: missing (required at {path or '<root>'}: {', '.join(required)})")
    values = {name: _convert(hints[name], data[name], _join(path, name), source) for name in data}
    return cls(**values)


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else str(key)


def _convert(annotation: Any, value: Any, path: str, source: str) -> Any:
    where = f"{source}: " if source else ""
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(annotation)
        if value is None and type(None) in options:
            return None
        errors = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _convert(option, value, path, source)
            except ConfigError as error:
                errors.append(error)
        raise errors[0]
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}{path}: expected a list, got {type(value).__name__} {brief(value)}")
        args = typing.get_args(annotation)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(args) != len(value):
                raise ConfigError(f"{where}{path}: expected {len(args)} items, got {len(value)}")
            items = [_convert(a, v, f"{path}[{i}]", source) for i, (a, v) in enumerate(zip(args, value))]
        else:
            item = args[0] if args else Any
            items = [_convert(item, v, f"{path}[{i}]", source) for i, v in enumerate(value)]
        return origin(items)
    if dataclasses.is_dataclass(annotation):
        return from_tree(annotation, value, path=path, source=source)
    if isinstance(annotation, type) and issubclass(annotation, enum.Enum):
        if isinstance(value, annotation):
            return value
        for member in annotation:
            if value == member.value or (isinstance(value, str) and value.lower() == member.name.lower()):
                return member
        raise ConfigError(f"{where}{path}: expected one of {[m.value for m in annotation]}, got {brief(value)}")
    if annotation is Any:
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}{path}: expected a bool, got {type(value).__name__} {brief(value)}")
        return value
    if annotation is int:
        if isinstance(value, float) and value.is_integer() and abs(value) <= 2**53:
            return int(value)  # `final_iterations: 3e4`, now that 3e4 reads as a float (exact up to 2^53)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}{path}: expected an int, got {type(value).__name__} {brief(value)}")
        return value
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}{path}: expected a float, got {type(value).__name__} {brief(value)}")
        return float(value)
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}{path}: expected a string, got {type(value).__name__} {brief(value)}")
        return value
    if isinstance(annotation, type) and issubclass(annotation, Path):
        if not isinstance(value, (str, Path)):
            raise ConfigError(f"{where}{path}: expected a path string, got {type(value).__name__} {brief(value)}")
        return Path(value)
    raise ConfigError(f"{where}{path}: unsupported field type {annotation!r}")


def to_tree(config: Any) -> Any:
    """A dataclass tree as plain YAML-ready values (enums by value, tuples as lists, paths as strings)."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return {f.name: to_tree(getattr(config, f.name)) for f in dataclasses.fields(config)}
    if isinstance(config, enum.Enum):
        return config.value
    if isinstance(config, (tuple, list)):
        return [to_tree(v) for v in config]
    if isinstance(config, Path):
        return str(config)
    return config


def dump_yaml(config: Any) -> str:
    """The resolved config as YAML text (loadable again by `load_config`)."""
    return dump_yaml_text(to_tree(config), sort_keys=False, default_flow_style=False)
