"""What wsplat relies on in Warp beyond its public API, checked in one place.

The launcher (launcher.py) builds Warp's array descriptors itself and replays recorded launch commands,
and the sort (sorting.py) hands wp.utils.radix_sort_pairs duck-typed buffers: each saves host time on
every render, and each leans on how a Warp version is built inside. pyproject.toml pins the Warp
versions this is known to hold for; `problems()` lists, naming each internal, what a Warp upgrade broke
(tests/wsplat/test_warp_internals.py fails on any).
"""

from __future__ import annotations

import ctypes
import inspect
import re

import warp as wp

from . import launcher, sorting

ARRAY_T_FIELDS = ["data", "grad", "shape", "strides", "ndim", "flags"]
LAUNCH_ATTRIBUTES = ("params", "params_addr", "fwd_args", "adj_args", "set_dim", "set_param_at_index", "launch")


@wp.kernel(enable_backward=False)
def _probe(x: wp.array(dtype=float), scale: float):
    x[wp.tid()] = x[wp.tid()] * scale


def _array_descriptor_problems() -> list[str]:
    array_t = launcher._array_t
    if array_t is None:
        return ["warp._src.types.array_t: not importable (launcher.array_view falls back to wp.from_torch)"]
    problems = []
    fields = [f[0] for f in array_t._fields_]
    if fields != ARRAY_T_FIELDS:
        problems.append(f"warp._src.types.array_t._fields_: {fields}, expected {ARRAY_T_FIELDS}")
    if not launcher._PACKED:
        problems.append(f"warp._src.types.array_t layout: size {ctypes.sizeof(array_t)}, shape/strides/ndim at "
                        f"{(array_t.shape.offset, array_t.strides.offset, array_t.ndim.offset)}; launcher._ONE_DIM "
                        "packs (16, 32, 48) in 64 bytes")
    for attribute in ("_type_", "_shape_"):
        if not hasattr(wp.vec3, attribute):
            problems.append(f"warp vector types' {attribute} (launcher._layout reads it)")
    return problems


def _launch_command_problems() -> list[str]:
    x = wp.zeros(4, dtype=float, device="cpu")
    command = wp.launch(_probe, dim=4, inputs=[x, 2.0], device="cpu", record_cmd=True)
    missing = [name for name in LAUNCH_ATTRIBUTES if not hasattr(command, name)]
    problems = [f"wp.launch(record_cmd=True) result ({type(command).__name__}): no attribute {name!r} "
                "(launcher._Replay and launcher._set_args use it)" for name in missing]
    if not missing and not isinstance(command.params, list):
        problems.append(f"Launch.params: a {type(command.params).__name__}, launcher._set_args assigns into a list")
    return problems


def _sort_problems() -> list[str]:
    source = inspect.getsource(wp.utils.radix_sort_pairs)
    read = set(re.findall(r"\b(?:keys|values)\.(\w+)", source))
    provided = set(sorting._SortBuffer.__slots__) | {"is_contiguous"}
    return [f"wp.utils.radix_sort_pairs reads keys/values.{name}, which sorting._SortBuffer does not provide"
            for name in sorted(read - provided)]


def problems() -> list[str]:
    """Every Warp internal wsplat relies on that this Warp does not provide as expected (empty: all hold)."""
    return _array_descriptor_problems() + _launch_command_problems() + _sort_problems()
