"""neds_slam: dense semantic RGB-D SLAM (NEDS-SLAM) on the wsplat Gaussian-splatting renderer.

The packages, lowest layer first (docs/architecture.md; tests/neds_slam/test_layers.py checks that imports
only go down): `common` and `kernels`; `datasets`; `configs` and `evaluation`; `slam` (front end, map, back
end) and `semantics`; `run`; `export` and `sweeps`; `viewer`; `commands` and `cli`.

Modules that lived at the top level before the packages (`neds_slam.tracking`, `neds_slam.pipeline`, ...)
stay importable under their old names: each old name is the moved module itself, not a copy.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

__version__ = "0.1.0"

#: Old top-level module -> where it lives now.
MOVED_MODULES = {
    "errors": "neds_slam.common.errors",
    "text_files": "neds_slam.common.text_files",
    "safe_yaml": "neds_slam.common.safe_yaml",
    "value_range": "neds_slam.common.value_range",
    "timing": "neds_slam.common.timing",
    "interrupts": "neds_slam.common.interrupts",
    "poses": "neds_slam.common.poses",
    "outputs": "neds_slam.common.outputs",
    "losses": "neds_slam.slam.losses",
    "fused": "neds_slam.slam.fused",
    "tracking": "neds_slam.slam.front_end.tracking",
    "icp": "neds_slam.slam.front_end.icp",
    "pyramid": "neds_slam.slam.front_end.pyramid",
    "gaussian_map": "neds_slam.slam.map.gaussian_map",
    "adam": "neds_slam.slam.map.adam",
    "densify": "neds_slam.slam.map.densify",
    "pruning": "neds_slam.slam.map.pruning",
    "view_pruning": "neds_slam.slam.map.view_pruning",
    "mapping": "neds_slam.slam.back_end.mapping",
    "keyframes": "neds_slam.slam.back_end.keyframes",
    "pipeline": "neds_slam.run.pipeline",
    "concurrent": "neds_slam.run.concurrent",
    "warmup": "neds_slam.run.warmup",
    "checkpoint": "neds_slam.run.checkpoint",
    "report": "neds_slam.run.report",
    "run_result": "neds_slam.run.result",
    "run_folder": "neds_slam.run.folder",
    "plots": "neds_slam.run.plots",
    "ablation": "neds_slam.sweeps.ablation",
}


class _MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports `neds_slam.<old>` (and `neds_slam.<old>.<sub>` of a moved package) as the module at its new
    place, so that code and pickles naming an old path keep working without a second copy of any module."""

    def find_spec(self, fullname, path=None, target=None):
        new = _new_name(fullname)
        return None if new is None else importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):
        return importlib.import_module(_new_name(spec.name))

    def exec_module(self, module):
        pass  # the module ran when it was imported under its new name


def _new_name(fullname: str) -> str | None:
    prefix, _, rest = fullname.partition(".")
    if prefix != __name__ or not rest:
        return None
    head, _, tail = rest.partition(".")
    new = MOVED_MODULES.get(head)
    return None if new is None else new + ("." + tail if tail else "")


if not any(isinstance(finder, _MovedModuleFinder) for finder in sys.meta_path):
    # First: a moved package's submodules would otherwise be found again, as copies, through its __path__.
    sys.meta_path.insert(0, _MovedModuleFinder())
