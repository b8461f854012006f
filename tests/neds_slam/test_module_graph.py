"""The import graphs of neds_slam and wsplat: no module imports a module that imports it back (directly or
through others), and wsplat imports nothing of neds_slam (the layers go one way).

Every import counts: top-level, inside a function, and under `if TYPE_CHECKING:`; a cycle that only typing
sees still ties the two modules together for a reader and breaks as soon as one import moves.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPOSITORY = Path(__file__).resolve().parents[2]
PACKAGE_ROOT = REPOSITORY / "neds_slam"


def module_name(path: Path) -> str:
    """The dotted name of a file of a package (`neds_slam/a/__init__.py` is `neds_slam.a`)."""
    parts = list(path.relative_to(REPOSITORY).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def import_graph(package_root: Path = PACKAGE_ROOT, *, within: bool = True) -> dict[str, set[str]]:
    """Each module of the package -> the modules it imports: of the package itself (`within`), or of
    either package of this repository.

    `from a.b import c` names the module `a.b.c` when there is one, else (c is a name in it) `a.b`.
    """
    files = {module_name(path): path for path in package_root.rglob("*.py")}
    known = files if within else {module_name(path): path for root in ("neds_slam", "wsplat")
                                  for path in (REPOSITORY / root).rglob("*.py")}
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
                    targets.add(submodule if submodule in known else base)
        graph[name] = {target for target in targets if target in known and target != name}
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
    assert "neds_slam.run.report" in graph["neds_slam.run.pipeline"]  # from neds_slam import report
    assert "neds_slam.configs" in graph["neds_slam.run.report"]  # from neds_slam.configs import RunConfig
    assert "neds_slam.run.report" in graph["neds_slam.viewer.live"]  # inside a method


def test_cycles_finds_a_cycle_through_three_modules():
    """A cycle a -> b -> c -> a is found as one component; the module outside it is not in it."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set()}
    assert cycles(graph) == [["a", "b", "c"]]


@pytest.mark.parametrize("package", ["neds_slam", "wsplat"])
def test_no_module_imports_a_module_that_imports_it_back(package):
    """No import cycle among a package's modules."""
    found = cycles(import_graph(REPOSITORY / package))
    assert not found, f"import cycles in {package}: " + "; ".join(" <-> ".join(c) for c in found)


def test_wsplat_imports_nothing_of_neds_slam():
    """The renderer stands alone: `import wsplat` works for graphics users without the SLAM."""
    graph = import_graph(REPOSITORY / "wsplat", within=False)
    assert "wsplat.rasterize" in graph["wsplat.torch_bridge"]  # the graph does see wsplat's imports
    leaks = {module: sorted(t for t in targets if t.startswith("neds_slam")) for module, targets in graph.items()}
    assert not {m: t for m, t in leaks.items() if t}
