"""neds_slam's packages form layers and imports only go down: a module imports its own package or a package
of a lower layer, never one of its own layer or above (docs/architecture.md draws the same table).

The graph is test_module_graph's: every import counts, top-level, inside a function or under TYPE_CHECKING.
"""

from __future__ import annotations

import re

import pytest

from tests.neds_slam.test_module_graph import PACKAGE_ROOT, REPOSITORY, import_graph

#: Lowest first. A package may import the packages of the layers before its own; packages of one layer are
#: independent of each other.
LAYERS: list[tuple[str, ...]] = [
    ("common", "kernels"),
    ("datasets",),
    ("configs", "evaluation"),
    ("slam", "semantics"),
    ("run",),
    ("export", "sweeps"),
    ("viewer",),
    ("commands",),
    ("cli",),
]

#: Inside `slam`: the sub-packages' layers, the same way (`view`, `losses`, `fused` and `depth_icp` are slam's own shared
#: modules, below all three).
SLAM_LAYERS: list[tuple[str, ...]] = [
    ("view", "losses", "fused", "depth_icp"),
    ("map",),
    ("front_end", "back_end"),
]


def layer_of(layers: list[tuple[str, ...]]) -> dict[str, int]:
    return {name: rank for rank, names in enumerate(layers) for name in names}


def part(module: str, depth: int) -> str | None:
    """The package (or module) at `depth` of a dotted name: part('neds_slam.slam.map.adam', 1) = 'slam'."""
    parts = module.split(".")
    return parts[depth] if len(parts) > depth else None


def upward_imports(graph: dict[str, set[str]], layers: list[tuple[str, ...]], depth: int,
                   within: str | None = None) -> list[str]:
    """'a -> b' for each import from a module to a package of its own layer (another package) or above,
    comparing the names at `depth` (1: neds_slam's packages; 2: inside `within`)."""
    rank = layer_of(layers)
    found = []
    for module, targets in sorted(graph.items()):
        if within is not None and not module.startswith(within + "."):
            continue
        source = part(module, depth)
        for target in sorted(targets):
            if within is not None and not target.startswith(within + "."):
                continue
            goal = part(target, depth)
            if source is None or goal is None or source == goal:
                continue
            if source not in rank or goal not in rank:
                found.append(f"{module} -> {target} (not in the layer table)")
            elif rank[goal] >= rank[source]:
                found.append(f"{module} -> {target}")
    return found


def test_every_package_is_in_the_layer_table():
    """Each package and module at the top of neds_slam (and of neds_slam.slam) has a layer: a new one must
    be placed before it lands."""
    top = {p.stem if p.suffix else p.name for p in PACKAGE_ROOT.iterdir()
           if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").is_file()}
    assert top == set(layer_of(LAYERS))
    slam = {p.stem if p.suffix else p.name for p in (PACKAGE_ROOT / "slam").iterdir()
            if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").is_file()}
    assert slam == set(layer_of(SLAM_LAYERS))


def test_no_module_is_left_loose_at_the_top():
    """neds_slam/ holds packages, and of modules only __init__.py and cli.py."""
    loose = sorted(p.name for p in PACKAGE_ROOT.glob("*.py"))
    assert loose == ["__init__.py", "cli.py"]


def test_no_package_imports_its_own_layer_or_above():
    """No import goes from a package to one of its layer or a higher one."""
    found = upward_imports(import_graph(), LAYERS, depth=1)
    assert not found, "imports against the layers:\n" + "\n".join(found)


def test_inside_slam_the_map_imports_neither_end_and_the_ends_not_each_other():
    """Inside neds_slam.slam: the map imports nothing of the front or back end, and those two nothing of
    each other."""
    found = upward_imports(import_graph(), SLAM_LAYERS, depth=2, within="neds_slam.slam")
    assert not found, "imports against slam's layers:\n" + "\n".join(found)


@pytest.mark.parametrize("layers, depth, within, edge", [
    (LAYERS, 1, None, ("neds_slam.sweeps.ablation", "neds_slam.commands.run")),  # the import issue 36 named
    (LAYERS, 1, None, ("neds_slam.slam.map.gaussian_map", "neds_slam.semantics.fusion")),  # a sibling
    (SLAM_LAYERS, 2, "neds_slam.slam", ("neds_slam.slam.map.pruning", "neds_slam.slam.back_end.keyframes")),
])
def test_an_upward_import_is_found(layers, depth, within, edge):
    """The check does see an import against the layers (each of these existed or could): added to the real
    graph, it is reported."""
    graph = import_graph()
    graph.setdefault(edge[0], set()).add(edge[1])
    assert f"{edge[0]} -> {edge[1]}" in upward_imports(graph, layers, depth, within)


def test_the_architecture_doc_draws_this_table():
    """docs/architecture.md's layer table lists the same packages in the same order as LAYERS."""
    text = (REPOSITORY / "docs" / "architecture.md").read_text()
    rows = re.findall(r"^\| (\d+) \| ([^|]+) \|", text, flags=re.M)
    drawn = [tuple(sorted(re.findall(r"`(\w+)`", names))) for _, names in rows]
    assert drawn == [tuple(sorted(names)) for names in LAYERS]
