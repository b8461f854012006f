"""The module paths from before the packages still import, as the moved modules themselves (one object, so
isinstance checks, monkeypatching and pickles agree between old and new names)."""

from __future__ import annotations

import importlib
import pickle

import pytest

import neds_slam
from neds_slam import MOVED_MODULES


@pytest.mark.parametrize("old, new", sorted(MOVED_MODULES.items()))
def test_an_old_name_is_the_module_at_its_new_place(old, new):
    """`import neds_slam.<old>` gives the very module object of its new path."""
    assert importlib.import_module(f"neds_slam.{old}") is importlib.import_module(new)


def test_a_submodule_of_a_moved_package_is_not_loaded_twice():
    """A moved package's submodule under its old path is the new module, not a second copy from its folder."""
    old = importlib.import_module("neds_slam.view_pruning.consistency")
    new = importlib.import_module("neds_slam.slam.map.view_pruning.consistency")
    assert old is new
    assert old.ViewConsistency.__module__ == "neds_slam.slam.map.view_pruning.consistency"


def test_documented_imports_of_before_still_work():
    """The imports docs and users wrote before the move (`from neds_slam.keyframes import View`, `from
    neds_slam import pipeline`, `neds_slam.commands.export.load_splats`) name the current objects."""
    from neds_slam import pipeline
    from neds_slam.commands.export import load_splats
    from neds_slam.export.run_inputs import load_splats as moved_load_splats
    from neds_slam.keyframes import View
    from neds_slam.slam.view import View as MovedView

    assert View is MovedView
    assert load_splats is moved_load_splats
    assert pipeline.run is neds_slam.run.run


def test_an_object_pickled_under_an_old_path_loads_as_the_new_class():
    """A pickle that names a class by its old module path (as files written before the move do) loads, as
    an instance of the class at its new place."""
    from neds_slam.common.timing import Timers

    data = pickle.dumps(Timers(), protocol=0)  # module names as text lines, so one can be swapped
    old_path = data.replace(b"neds_slam.common.timing", b"neds_slam.timing")
    assert old_path != data
    assert type(pickle.loads(old_path)) is Timers


def test_a_name_that_never_existed_is_still_an_import_error():
    """The alias finder only answers for moved modules: an unknown neds_slam module is an ImportError."""
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("neds_slam.no_such_module")
