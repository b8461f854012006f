"""YAML from the user's files, bounded: aliases and duplicate keys are refused.

PyYAML's safe loader still expands aliases: a few lines of `&a [*b, *b, ...]` (an "alias bomb") become a
value of billions of items once anything walks it (an error message printing it took 38 s and a
MemoryError under 4 GB). No config, camera.yaml or sweep spec here needs an alias, so `BoundedLoader`
refuses the first one, naming its line. A key given twice in one mapping is refused too: PyYAML keeps
the last silently, so `iterations: 40` above `iterations: 4` ran with 4. Nesting is bounded too
(`MAX_DEPTH`): PyYAML composes nested collections recursively, so a file nested a few thousand levels
deep was a RecursionError.

Numbers such as `1e-3`, `1E5` and `-2e+4` are floats here: YAML 1.1 (PyYAML's) wants a dot and a signed
exponent (`1.0e-3`) and read the rest as strings, so `lr: 1e-3` came back as "expected a float, got str".
"""

from __future__ import annotations

import re
from typing import Any

import yaml

MERGE_TAG = "tag:yaml.org,2002:merge"
#: The longest YAML text read (characters): the largest preset is about 3 kB.
MAX_CHARACTERS = 1_000_000
#: The deepest nesting of mappings and lists accepted (a config is 4 deep; 64 is no real file's).
MAX_DEPTH = 64
INT_TAG = "tag:yaml.org,2002:int"
#: An integer: decimal digits (leading zeros are decimal, not octal), or 0x hex; `_` allowed between digits.
PLAIN_INT = re.compile(r"^[-+]?(?:[0-9][0-9_]*|0x[0-9a-fA-F_]+)$")
#: A float with an exponent, with or without a dot or the exponent's sign: 1e-3, 1E5, -2e+4, .5e3, 2.e-2.
EXPONENT_FLOAT = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


class BoundedLoader(yaml.SafeLoader):
    """The safe loader without aliases, without duplicate keys and without nesting deeper than `MAX_DEPTH`
    (errors are `yaml.MarkedYAMLError`s with the line, so `neds_slam.common.errors.yaml_error_text` shows
    them like any syntax error), reading `EXPONENT_FLOAT` numbers as floats."""

    _depth = 0  # collections open around the node being composed

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(None, None, f"found an alias (*{event.anchor}); aliases are not "
                                              "accepted here, write the value out", event.start_mark)
        if not self.check_event(yaml.CollectionStartEvent):
            return super().compose_node(parent, index)
        if self._depth >= MAX_DEPTH:
            raise yaml.composer.ComposerError(None, None, f"nesting deeper than {MAX_DEPTH} levels",
                                              self.peek_event().start_mark)
        self._depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        check_unique_keys(self, node)
        return super().construct_mapping(node, deep=deep)


BoundedLoader.add_implicit_resolver("tag:yaml.org,2002:float", EXPONENT_FLOAT, list("-+0123456789."))
# Integers as YAML 1.2 and every user reads them: YAML 1.1 took `010` for octal 8, `1:30` for sexagesimal 90
# (a sweep's frame range written unquoted) and `0b11` for binary. Decimal digits (with `_`) or 0x hex only;
# anything else with a colon stays a string.
for _first, _resolvers in BoundedLoader.yaml_implicit_resolvers.items():
    _resolvers[:] = [(tag, regexp) for tag, regexp in _resolvers if tag != INT_TAG]
BoundedLoader.add_implicit_resolver(INT_TAG, PLAIN_INT, list("-+0123456789"))


def _construct_plain_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    text = loader.construct_scalar(node).replace("_", "")
    sign = -1 if text.startswith("-") else 1
    digits = text.lstrip("-+")
    return sign * (int(digits, 16) if digits.lower().startswith("0x") else int(digits, 10))


BoundedLoader.add_constructor(INT_TAG, _construct_plain_int)


class QuotingDumper(yaml.SafeDumper):
    """The safe dumper quoting the strings `BoundedLoader` would read as floats (a config named `1e5`), so
    what it writes loads back as it was."""


QuotingDumper.add_implicit_resolver("tag:yaml.org,2002:float", EXPONENT_FLOAT, list("-+0123456789."))
# ... and the strings it would read as integers (`08`, which YAML 1.1 took for text).
QuotingDumper.add_implicit_resolver(INT_TAG, PLAIN_INT, list("-+0123456789"))


def dump_yaml(data: Any, **options: Any) -> str:
    """`data` as YAML text that `load_yaml` reads back equal (`yaml.safe_dump`'s options)."""
    return yaml.dump(data, Dumper=QuotingDumper, **options)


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
        yaml.YAMLError: invalid YAML, an alias, a duplicate key, nesting deeper than `MAX_DEPTH` (the
            message says where), a text longer than `MAX_CHARACTERS`.
    """
    if len(text) > MAX_CHARACTERS:  # PyYAML reads about 100 kB a second: a 2 MB file took 17 s to refuse
        raise yaml.YAMLError(f"longer than {MAX_CHARACTERS // 1000} kB ({len(text) // 1000} kB); a config, "
                             "camera.yaml or sweep spec is a few kB")
    loader = BoundedLoader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()
