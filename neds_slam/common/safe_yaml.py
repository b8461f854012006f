"""YAML from the user's files, bounded: aliases and duplicate keys are refused.

PyYAML's safe loader still expands aliases: a few lines of `&a [*b, *b, ...]` (an "alias bomb") become a
value of billions of items once anything walks it (an error message printing it took 38 s and a
MemoryError under 4 GB). No config, camera.yaml or sweep spec here needs an alias, so `BoundedLoader`
refuses the first one, naming its line. A key given twice in one mapping is refused too: PyYAML keeps
the last silently, so `iterations: 40` above `iterations: 4` ran with 4.
"""

from __future__ import annotations

from typing import Any

import yaml

MERGE_TAG = "tag:yaml.org,2002:merge"


class BoundedLoader(yaml.SafeLoader):
    """The safe loader without aliases and without duplicate keys (errors are `yaml.MarkedYAMLError`s
    with the line, so `neds_slam.common.errors.yaml_error_text` shows them like any syntax error)."""

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(None, None, f"found an alias (*{event.anchor}); aliases are not "
                                              "accepted here, write the value out", event.start_mark)
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        check_unique_keys(self, node)
        return super().construct_mapping(node, deep=deep)


def check_unique_keys(loader: yaml.SafeLoader, node: yaml.MappingNode) -> None:
    """Raise a ConstructorError at the second occurrence of a key of the mapping `node`."""
    first_line: dict[Any, int] = {}
    for key_node, _ in node.value:
        if key_node.tag == MERGE_TAG:
            continue
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            continue  # an unhashable key is refused by the constructor itself, with its own message
        if key in first_line:
            raise yaml.constructor.ConstructorError(
                "while constructing a mapping", node.start_mark,
                f"found the key {key!r} twice (first on line {first_line[key]})", key_node.start_mark)
        first_line[key] = key_node.start_mark.line + 1


def load_yaml(text: str) -> Any:
    """The single document in `text`, loaded by `BoundedLoader`.

    Raises:
        yaml.YAMLError: invalid YAML, an alias, a duplicate key (the message says where).
    """
    loader = BoundedLoader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()
