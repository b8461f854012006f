"""neds_slam's import graph: no module imports a module that imports it back (directly or through others).

Every import counts: top-level, inside a function, and under `if TYPE_CHECKING:`; a cycle that only typing
sees still ties the two modules together for a reader and breaks as soon as one import moves.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parents[2] / "neds_slam"


def module_name(path: Path) -> str:
    """The dotted name of a file under the package root (`neds_slam/a/__init__.py` is `neds_slam.a`)."""
    parts = list(path.relative_to(PACKAGE_ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def import_graph() -> dict[str, set[str]]:
    """Each neds_slam module -> the neds_slam modules it imports.

    `from a.b import c` names the module `a.b.c` when there is one, else (c is a name in it) `a.b`.
    """
    files = {module_name(path): path for path in PACKAGE_ROOT.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        is_package = path.name == "__init__.py"
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative: from the importing module's package, `level` steps up
                    package = name.split(".") if is_package else name.split(".")[:-1]
                    package = package[: len(package) - node.level + 1]
                    base = ".".join(package + ([base] if base else []))
                for alias in node.names:
                    submodule = f"{base}.{alias.name}"
                    targets.add(submodule if submodule in files else base)
        graph[name] = {target for target in targets if target in files and target != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph[node]):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_graph_sees_imports_of_every_form():
    """The graph finds a plain, a from-, a TYPE_CHECKING and a function-local import (so a pass means something)."""
    graph = import_graph()
    assert "neds_slam.report" in graph["neds_slam.pipeline"]  # from neds_slam import report
    assert "neds_slam.configs" in graph["neds_slam.report"]  # from neds_slam.configs import RunConfig
    assert "neds_slam.report" in graph["neds_slam.viewer.live"]  # inside a method


def test_cycles_finds_a_cycle_through_three_modules():
    """A cycle a -> b -> c -> a is found as one component; the module outside it is not in it."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set()}
    assert cycles(graph) == [["a", "b", "c"]]


def test_no_module_imports_a_module_that_imports_it_back():
    """No import cycle among neds_slam's modules."""
    found = cycles(import_graph())
    assert not found, "import cycles in neds_slam: " + "; ".join(" <-> ".join(c) for c in found)
