"""YAML parsed with the line of every key and list item, so errors can name the spec line."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from neds_slam.common.errors import yaml_error_text
from neds_slam.common.safe_yaml import BoundedLoader, check_unique_keys
from neds_slam.common.text_files import TextFileError, read_text

PathKey = tuple  # a path of keys and list indices from the document's root


@dataclass
class LinedDocument:
    """A parsed YAML document and the 1-based line of each key or list item, by its path from the root."""

    source: Path
    data: Any
    lines: dict[PathKey, int] = field(default_factory=dict)

    def line_of(self, path: PathKey) -> int | None:
        """The line of `path`, or of its nearest ancestor that has one (None for the root)."""
        path = tuple(path)
        while path:
            if path in self.lines:
                return self.lines[path]
            path = path[:-1]
        return None

    def where(self, path: PathKey) -> str:
        """'<file>:<line>' of `path` (just the file where no line is known)."""
        line = self.line_of(path)
        return f"{self.source}:{line}" if line is not None else str(self.source)


class YamlSyntaxError(ValueError):
    """The text is not valid YAML (the message says where)."""


def load_lined(path: Path) -> LinedDocument:
    """Parses the YAML file at `path` (safe tags only, no aliases, no duplicate keys: `BoundedLoader`)
    with every key's and item's line.

    Raises:
        YamlSyntaxError: '<file>:<line>: not valid YAML: ...' (or '<file>: ...' for text that is not UTF-8).
    """
    try:
        text = read_text(path)
    except TextFileError as error:
        raise YamlSyntaxError(str(error)) from None
    loader = BoundedLoader(text)
    try:
        node = loader.get_single_node()
        document = LinedDocument(path, None)
        document.data = _build(loader, node, (), document.lines) if node is not None else None
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        raise YamlSyntaxError(f"{where}: not valid YAML: {yaml_error_text(error)}") from None
    finally:
        loader.dispose()
    return document


def _build(loader: yaml.SafeLoader, node: yaml.Node, path: PathKey, lines: dict[PathKey, int]) -> Any:
    if isinstance(node, yaml.MappingNode):
        check_unique_keys(loader, node)
        loader.flatten_mapping(node)  # merge keys (<<) as the safe loader resolves them
        result = {}
        for key_node, value_node in node.value:
            key = loader.construct_object(key_node, deep=True)
            lines[path + (key,)] = key_node.start_mark.line + 1
            result[key] = _build(loader, value_node, path + (key,), lines)
        return result
    if isinstance(node, yaml.SequenceNode):
        items = []
        for index, item_node in enumerate(node.value):
            lines[path + (index,)] = item_node.start_mark.line + 1
            items.append(_build(loader, item_node, path + (index,), lines))
        return items
    return loader.construct_object(node, deep=True)
