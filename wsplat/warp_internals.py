"""Every use wsplat makes of Warp beyond its public API, in this one module, with the check of each.

The launcher's "packed" path (launcher.py) takes three shortcuts past Warp's public API, each measured to
save host time on every render (docs/wsplat.md, "Upgrading Warp"):

- `packed_descriptor` builds Warp's array descriptor (`warp._src.types.array_t`) straight from a torch
  tensor's address, shape and strides: one struct.pack where wp.from_torch(return_ctype=True) runs its
  checks and array_t's Python constructor.
- `set_args` writes a recorded launch's argument slots (`Launch.params`, `Launch.params_addr`) directly,
  and `forget_recorded_args` drops the argument list a recorded command keeps (`Launch.fwd_args`).
- `SortBuffer` hands wp.utils.radix_sort_pairs a duck-typed buffer instead of a wp.array per sort input.

Both paths also read a kernel's argument list (`kernel_arguments`: `Kernel.adj.args`, which Warp has no
public accessor for, and which its own public Launch.set_param_at_index reads), to check each array
argument's dimensionality per call.

The shortcuts lean on how a Warp version is built inside, so they are used only on the versions listed in
PACKED_VERSIONS, and only when the layout checks below hold (`packed_path_problems`); on any other Warp
the launcher takes the public path (wp.from_torch descriptors, Launch.set_param_at_index_from_ctype,
wp.from_torch arrays for the sort), which computes the same images. `problems()` lists, naming each
internal, what a Warp upgrade broke (tests/wsplat/test_warp_internals.py fails on any).
"""

from __future__ import annotations

import ctypes
import inspect
import math
import re
import struct

import torch
import warp as wp

PACKED_VERSIONS = ("1.19.", "1.20.")
"""Warp versions (prefixes of wp.config.version) on which the internals below were checked
(tests/wsplat/test_warp_internals.py): 1.19 on CUDA and the CPU, 1.20 on the CPU."""

try:  # Warp's array descriptor, which wp.from_torch(return_ctype=True) builds
    from warp._src.types import array_t
except ImportError:  # pragma: no cover - a Warp that moved it: the public path serves instead
    array_t = None

ARRAY_T_FIELDS = ["data", "grad", "shape", "strides", "ndim", "flags"]
LAUNCH_ATTRIBUTES = ("params", "params_addr", "fwd_args", "adj_args")

# array_t's memory layout (data, grad, shape[4], strides[4], ndim, flags), so that a one-dimensional
# descriptor (most of a render's ~70) is one struct.pack instead of array_t's Python constructor.
_ONE_DIM = struct.Struct("=QQi12xi12xHH4x")


def _layout_holds() -> bool:
    return (array_t is not None and [f[0] for f in array_t._fields_] == ARRAY_T_FIELDS
            and ctypes.sizeof(array_t) == _ONE_DIM.size
            and (array_t.shape.offset, array_t.strides.offset, array_t.ndim.offset) == (16, 32, 48))


LAYOUT_HOLDS = _layout_holds()

_layouts: dict = {}


def _dtype_layout(dtype) -> tuple:
    """(bytes per scalar, trailing shape, its contiguous strides, torch scalar type) of a Warp dtype."""
    layout = _layouts.get(dtype)
    if layout is None:
        scalar = dtype._type_
        inner = tuple(getattr(dtype, "_shape_", ()))
        inner_strides = tuple(math.prod(inner[i + 1:]) for i in range(len(inner)))
        # Only float32- and int32-based dtypes take the fast path; any other goes to wp.from_torch.
        torch_dtype = {ctypes.c_float: torch.float32, ctypes.c_int32: torch.int32}.get(scalar)
        layout = _layouts[dtype] = (ctypes.sizeof(scalar), inner, inner_strides, torch_dtype)
    return layout


def packed_descriptor(t: torch.Tensor, dtype):
    """The array descriptor wp.from_torch(t, dtype, requires_grad=False, return_ctype=True) builds, made
    directly, for a float32 or int32 tensor whose trailing dims are the dtype's and laid out contiguously
    (outer dims may be strided); None for anything else (the caller then asks wp.from_torch, which also
    gives its error messages). Only called where LAYOUT_HOLDS."""
    scalar_bytes, inner, inner_strides, torch_dtype = _layouts.get(dtype) or _dtype_layout(dtype)
    shape = t.shape
    stride = t.stride()
    outer = len(shape) - len(inner)
    if t.dtype is not torch_dtype or outer < 0 or shape[outer:] != inner or stride[outer:] != inner_strides:
        return None
    if outer == 1:
        try:
            packed = _ONE_DIM.pack(t.data_ptr(), 0, shape[0], stride[0] * scalar_bytes, 1, 0)
        except struct.error:  # Warp's array shapes and byte strides are int32
            raise ValueError(f"a tensor of shape {list(shape)} and strides {list(stride)} exceeds Warp's "
                             f"int32 array shape or byte stride") from None
        descriptor = array_t.from_buffer_copy(packed)
    elif outer == 0:
        descriptor = array_t(t.data_ptr(), 0, 1, (1,), (scalar_bytes,))
    else:
        descriptor = array_t(t.data_ptr(), 0, outer, shape[:outer], [x * scalar_bytes for x in stride[:outer]])
    descriptor._ref = t  # keeps the memory alive as long as the descriptor
    return descriptor


def set_args(command, args: list) -> None:
    """Writes a call's arguments into a recorded launch command's slots: array descriptors and other
    ctypes structures as they are, Python ints and floats into the slot's existing ctypes scalar; anything
    else (a wp.array, say) through set_param_at_index, which packs and checks it."""
    params = command.params
    addresses = command.params_addr
    for index, value in enumerate(args, start=1):  # params[0] is the launch bounds
        if isinstance(value, ctypes.Structure):
            params[index] = value
            if addresses:  # CUDA takes an array of argument addresses
                addresses[index] = ctypes.addressof(value)
        elif isinstance(value, (int, float)) and params[index] is not None:
            params[index].__init__(value)
        else:
            command.set_param_at_index(index - 1, value)


def release_arrays(command, array_slots: list) -> None:
    """Lets go of a launched command's array descriptors (each keeps its torch tensor alive)."""
    params = command.params
    for index, _ in array_slots:
        if isinstance(params[index + 1], ctypes.Structure):
            params[index + 1] = None  # every argument is set again before the next launch


def forget_recorded_args(command) -> None:
    """Drops the argument list a recorded command keeps of the call that recorded it (kept for Warp's
    capture relocations, which a replay through set_args never updates): else that call's tensors would
    stay alive for the whole process, and a capture would record stale pointers instead of failing."""
    command.fwd_args = None
    command.adj_args = None


class SortBuffer:
    """What wp.utils.radix_sort_pairs reads of its arrays (device, dtype, size, contiguity, address), for a
    contiguous int32 or float32 torch tensor: a wp.from_torch array costs microseconds to make, four a
    render."""

    __slots__ = ("device", "dtype", "size", "ptr", "_tensor")
    is_contiguous = True

    def __init__(self, t: torch.Tensor, device, dtype):
        self.device = device
        self.dtype = dtype
        self.size = t.numel()
        self.ptr = t.data_ptr()
        self._tensor = t


def kernel_arguments(kernel) -> list[tuple[str, int | None]]:
    """(name, array dimensionality or None for a non-array) of each of a kernel's arguments, in order."""
    return [(a.label, getattr(a.type, "ndim", None) if wp.types.is_array(a.type) else None) for a in kernel.adj.args]


# ------------------------------------------------------------------------------------------------
# the checks


def version_has_packed_path(version: str | None = None) -> bool:
    """Whether the internals were checked on this Warp version (wp.config.version when None)."""
    return (version or wp.config.version).startswith(PACKED_VERSIONS)


def _array_descriptor_problems() -> list[str]:
    if array_t is None:
        return ["warp._src.types.array_t: not importable (packed_descriptor builds it)"]
    problems = []
    fields = [f[0] for f in array_t._fields_]
    if fields != ARRAY_T_FIELDS:
        problems.append(f"warp._src.types.array_t._fields_: {fields}, expected {ARRAY_T_FIELDS}")
    if not LAYOUT_HOLDS:
        problems.append(f"warp._src.types.array_t layout: size {ctypes.sizeof(array_t)}, shape/strides/ndim at "
                        f"{(array_t.shape.offset, array_t.strides.offset, array_t.ndim.offset)}; _ONE_DIM "
                        "packs (16, 32, 48) in 64 bytes")
    for attribute in ("_type_", "_shape_"):
        if not hasattr(wp.vec3, attribute):
            problems.append(f"warp vector types' {attribute} (_dtype_layout reads it)")
    return problems


@wp.kernel(enable_backward=False)
def _probe(x: wp.array(dtype=float), scale: float):
    x[wp.tid()] = x[wp.tid()] * scale


def _launch_command_problems() -> list[str]:
    x = wp.zeros(4, dtype=float, device="cpu")
    command = wp.launch(_probe, dim=4, inputs=[x, 2.0], device="cpu", record_cmd=True)
    try:
        arguments = kernel_arguments(_probe)
    except AttributeError as error:
        return [f"wp.Kernel.adj.args (warp_internals.kernel_arguments, both launch paths): {error}"]
    if arguments != [("x", 1), ("scale", None)]:
        return [f"warp_internals.kernel_arguments of a (x: array, scale: float) kernel: {arguments}"]
    missing = [name for name in LAUNCH_ATTRIBUTES if not hasattr(command, name)]
    problems = [f"wp.launch(record_cmd=True) result ({type(command).__name__}): no attribute {name!r} "
                "(set_args and forget_recorded_args use it)" for name in missing]
    if not missing and not isinstance(command.params, list):
        problems.append(f"Launch.params: a {type(command.params).__name__}, set_args assigns into a list")
    return problems


def sort_problems() -> list[str]:
    """What wp.utils.radix_sort_pairs reads of its arrays that SortBuffer does not provide."""
    source = inspect.getsource(wp.utils.radix_sort_pairs)
    read = set(re.findall(r"\b(?:keys|values)\.(\w+)", source))
    provided = set(SortBuffer.__slots__) | {"is_contiguous"}
    return [f"wp.utils.radix_sort_pairs reads keys/values.{name}, which warp_internals.SortBuffer does not provide"
            for name in sorted(read - provided)]


def packed_path_problems(version: str | None = None) -> list[str]:
    """Why the launcher cannot take the packed path on this Warp (empty: it can). Cheap (no kernel is
    compiled): the version, the descriptor layout and the sort's reads."""
    version = version or wp.config.version
    found = [] if version_has_packed_path(version) else [
        f"warp-lang {version} is not in warp_internals.PACKED_VERSIONS {PACKED_VERSIONS}"]
    if not LAYOUT_HOLDS:
        found.append("warp._src.types.array_t's layout is not the one packed_descriptor writes")
    return found + sort_problems()


def problems() -> list[str]:
    """Every Warp internal wsplat relies on that this Warp does not provide as expected (empty: all hold),
    whatever the version."""
    return _array_descriptor_problems() + _launch_command_problems() + sort_problems()
