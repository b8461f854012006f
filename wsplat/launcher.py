"""Kernel launches at a fraction of wp.launch's host cost: argument views and replayed launch commands.

wsplat's render and neds_slam's fused steps launch small kernels thousands of times per second, so each
microsecond of Python per launch shows on a GPU machine. Two tools, public for code built on wsplat:
`array_view` (a torch tensor as a kernel argument, zero-copy) and `launch` (a recorded launch replayed).

wp.launch checks and packs every argument on each call (~50-80 us of Python for a render's kernels with
20 arguments). A render launches the same few kernels every time with new buffers, so each (kernel,
device, block width, slot) keeps one recorded wp.Launch, and a call only swaps in the new argument
descriptors and dimensions. The first call of a key goes through wp.launch(record_cmd=True), which
checks the arguments as usual. Later calls set array descriptors (array_view's) and Python ints and
floats straight into the command without checks, so they must come in the kernel's order and types;
anything else (a wp.array, say) is packed and checked as wp.launch would.

Descriptors and replays are filled one of two ways (PATHS, chosen by wsplat.configure(launch=...)):
'packed' through the Warp internals of warp_internals.py, which measured faster, on the Warp versions
they were checked on; 'public' through Warp's public API alone, automatically on any other version.

Two threads may launch at once (a tracking and a mapping thread, the parts of a CPU render): each thread
records and replays commands of its own (a command is filled and then launched, so two threads sharing
one would race), the first recording of each is serialised (Warp's module loading is not thread-safe),
CPU tile kernels run one at a time (Warp's CPU tile kernels share one static shared-memory arena), and
a CUDA launch goes to the calling thread's current torch stream (torch keeps one per thread). `slot`
tells apart concurrent launches of one kernel from one thread's work split further. After its launch a
command lets go of the array descriptors (each keeps its torch tensor alive), so no render's buffers
outlive the render.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import threading

import torch
import warp as wp

from . import warp_internals as _internals

PATHS = ("packed", "public")
"""How replays are filled: 'packed' takes the shortcuts of warp_internals (descriptors struct-packed,
argument slots written directly, duck-typed sort buffers), 'public' only Warp's public API
(wp.from_torch(..., return_ctype=True) descriptors, Launch.set_param_at_index_from_ctype, wp.from_torch
arrays for the sort). Both launch the same kernels with the same arguments: the images are the same."""

_per_thread = threading.local()
"""Each thread's recorded launch commands (`commands`), by (kernel, device, block width, slot)."""
_record_lock = threading.Lock()
_cpu_tile_lock = threading.Lock()
"""Held while a CPU tile kernel runs: Warp's CPU tile kernels share one static shared-memory arena."""

_DESCRIPTOR = type(wp.from_torch(torch.empty(0), return_ctype=True))
"""The type of Warp's array descriptors, as wp.from_torch(return_ctype=True) makes them."""
_NULL_DESCRIPTOR = wp.from_torch(torch.empty(0), return_ctype=True)
"""What a public-path command holds in its array slots between launches (it keeps no buffer alive)."""

_packed: bool | None = None
"""Whether launches take the packed path (None: not decided yet; `select_path`, `_decide_path`)."""


def select_path(path: str | None) -> None:
    """Makes every later launch (and array_view) take `path`: 'packed', 'public', or None for the
    automatic choice (packed where warp_internals.packed_path_problems() finds nothing, else public).
    wsplat.configure(launch=...) calls it. ValueError for an unknown name, or for 'packed' on a Warp
    whose internals it cannot rely on (naming what is missing)."""
    global _packed
    if path is not None and path not in PATHS:
        raise ValueError(f"unknown launch path {path!r}; one of {list(PATHS)} (or None for the automatic choice)")
    if path == "packed":
        missing = _internals.packed_path_problems()
        if missing:
            raise ValueError("the packed launch path is not available on this Warp: " + "; ".join(missing))
    _packed = None if path is None else path == "packed"


def _decide_path() -> bool:
    global _packed
    if _packed is None:
        _packed = not _internals.packed_path_problems()
    return _packed


def launch_path() -> str:
    """The path launches take now: 'packed' or 'public'."""
    return "packed" if _decide_path() else "public"


def _thread_commands() -> dict:
    commands = getattr(_per_thread, "commands", None)
    if commands is None:
        commands = _per_thread.commands = {}
    return commands


WARP_SCALARS = {torch.float32: wp.float32, torch.int32: wp.int32}


def array_view(t: torch.Tensor, dtype=None):
    """Zero-copy kernel-argument view of a torch tensor: a bare Warp array descriptor, the cheapest thing
    a launch takes (a render passes ~70 of them, and on a GPU machine their host time counts).

    Args:
        t: the tensor; its memory is shared, not copied, and kept alive as long as the descriptor.
        dtype: the kernel argument's Warp dtype (wp.vec3 for an [N, 3] float32 tensor viewed as
            wp.array(dtype=wp.vec3), ...); None takes the tensor's scalar type.

    The descriptor is wp.from_torch(t, dtype, requires_grad=False, return_ctype=True)'s. On the packed
    path it is built directly (warp_internals.packed_descriptor) for float32 or int32 tensors whose
    trailing dims are the dtype's and laid out contiguously; anything else goes through wp.from_torch,
    which also gives its error messages."""
    if dtype is None:
        dtype = WARP_SCALARS.get(t.dtype)
    if dtype is not None and (_packed if _packed is not None else _decide_path()):
        descriptor = _internals.packed_descriptor(t, dtype)
        if descriptor is not None:
            return descriptor
    return wp.from_torch(t, dtype=dtype, requires_grad=False, return_ctype=True)


def _key(kernel, device, block_dim: int, slot: int) -> tuple:
    return (kernel, device.ordinal if device.is_cuda else -1, block_dim, slot)  # Warp devices are not hashable


def _array_dims(kernel) -> list:
    """Each argument's array dimensionality (None for a non-array)."""
    return [ndim for _, ndim in _internals.kernel_arguments(kernel)]


def _check_dims(kernel, dims: list, args: list) -> None:
    """Array descriptors pass into a launch unchecked, and one of the wrong dimensionality reads out of
    bounds: refuse it with the argument's name instead."""
    if len(args) != len(dims):
        raise ValueError(f"{kernel.key}: expected {len(dims)} arguments, got {len(args)}")
    for (label, _), ndim, value in zip(_internals.kernel_arguments(kernel), dims, args):
        if ndim is not None and isinstance(value, ctypes.Structure) and value.ndim != ndim:
            raise ValueError(f"{kernel.key}: argument {label!r} expects a {ndim}-d array, got a {value.ndim}-d one")


def _set_args_public(command, args: list) -> None:
    """Swaps a call's arguments into a recorded command with Warp's public setters: descriptors and
    Python scalars as they are (set_param_at_index_from_ctype: no conversion, as on the packed path),
    anything else (a wp.array, say) packed and checked (set_param_at_index)."""
    set_ctype = command.set_param_at_index_from_ctype
    for index, value in enumerate(args):
        if isinstance(value, (ctypes.Structure, int, float)):
            set_ctype(index, value)
        else:
            command.set_param_at_index(index, value)


class _Replay:
    """A recorded launch command and what a replay needs to know of its kernel's arguments, worked out
    once: which are arrays (and of which dimensionality), and the last launch dimensions."""

    __slots__ = ("command", "kernel", "dims", "array_slots", "full_dim")

    def __init__(self, command, kernel, dims: list, full_dim: tuple):
        self.command = command
        self.kernel = kernel
        self.dims = dims
        self.array_slots = [(index, ndim) for index, ndim in enumerate(dims) if ndim is not None]
        self.full_dim = full_dim

    def set_args(self, args: list, full_dim: tuple, packed: bool) -> None:
        """Swaps in a call's arguments (and its dimensions, when they changed: Warp rebuilds and
        re-validates the launch bounds on every set_dim)."""
        if len(args) != len(self.dims) or any(type(args[index]) is _DESCRIPTOR and args[index].ndim != ndim
                                               for index, ndim in self.array_slots):
            _check_dims(self.kernel, self.dims, args)  # raises, naming the argument
        if full_dim != self.full_dim:
            self.command.set_dim(full_dim)
            self.full_dim = full_dim
        if packed:
            _internals.set_args(self.command, args)
        else:
            _set_args_public(self.command, args)

    def release(self, packed: bool) -> None:
        """Lets go of the launched arguments' descriptors (each keeps its torch tensor alive)."""
        if packed:
            _internals.release_arrays(self.command, self.array_slots)
        else:
            set_ctype = self.command.set_param_at_index_from_ctype
            for index, _ in self.array_slots:
                set_ctype(index, _NULL_DESCRIPTOR)


def launch(kernel, dim: tuple, inputs: list, outputs: list, device, *, block_dim: int = 0, tiled: bool = False,
           slot: int = 0) -> None:
    """Runs kernel over `dim` (with a trailing block dimension when `tiled`, as wp.launch_tiled) on the
    device's current stream.

    Args:
        kernel: a wp.Kernel.
        dim: launch dimensions (without the block dimension when tiled).
        inputs, outputs: the kernel's arguments in order: array descriptors, ints, floats.
        device: a wp.Device.
        block_dim: threads per block (0: Warp's default); required when tiled.
        tiled: launch as wp.launch_tiled, the block index space extended by block_dim.
        slot: distinct per CPU thread launching the same kernel concurrently.
    """
    full_dim = (*dim, block_dim) if tiled else tuple(dim)
    if math.prod(full_dim) == 0:
        return  # wp.launch does nothing for an empty grid either
    packed = _packed if _packed is not None else _decide_path()
    key = _key(kernel, device, block_dim, slot)
    args = [*inputs, *outputs]
    commands = _thread_commands()
    replay = commands.get(key)
    if replay is None:
        dims = _array_dims(kernel)
        _check_dims(kernel, dims, args)
        kwargs = dict(block_dim=block_dim) if block_dim else {}
        with _record_lock:  # loads the kernel's module on first use, which must not happen twice at once
            command = wp.launch(kernel, dim=full_dim, inputs=inputs, outputs=outputs, device=device,
                                record_tape=False, record_cmd=True, **kwargs)
        if packed:
            # The packed path never updates the command's copy of the recording call's arguments.
            _internals.forget_recorded_args(command)
        replay = commands[key] = _Replay(command, kernel, dims, full_dim)
    else:
        replay.set_args(args, full_dim, packed)
    try:
        if device.is_cuda:
            replay.command.launch(thread_cuda_stream(device))
        elif tiled:
            with _cpu_tile_lock:
                replay.command.launch()
        else:
            replay.command.launch()
    finally:
        replay.release(packed)


_torch_cuda_devices: dict[int, torch.device] = {}


def _torch_cuda_device(device) -> torch.device:
    """The torch device of a CUDA wp.Device (made once per ordinal)."""
    found = _torch_cuda_devices.get(device.ordinal)
    if found is None:
        found = _torch_cuda_devices[device.ordinal] = torch.device("cuda", device.ordinal)
    return found


def thread_cuda_stream(device) -> wp.Stream:
    """Warp's wrapper of the calling thread's current torch stream on the CUDA wp.Device `device` (torch
    keeps a current stream per thread; Warp keeps one per device, shared by every thread)."""
    return _warp_stream(_torch_cuda_device(device))


_warp_streams: dict[tuple[int, int], wp.Stream] = {}
"""Warp's wrapper of each torch stream seen, made once: wrapping registers the stream with Warp's runtime
(and unregistering happens when the wrapper is collected), a cost paid twice per render otherwise."""


def _warp_stream(device: torch.device) -> wp.Stream:
    torch_stream = torch.cuda.current_stream(device)
    key = (torch_stream.device_index, torch_stream.cuda_stream)
    stream = _warp_streams.get(key)
    if stream is None:
        stream = _warp_streams[key] = wp.stream_from_torch(torch_stream)  # keeps torch_stream alive
    return stream


def stream_key(device: torch.device) -> int:
    """The calling thread's current CUDA stream on `device` as a cache key (0 on the CPU). Caches of tensors
    that a render only reads key on it: an entry evicted and freed while another stream still reads it
    would go back to its own stream's pool and be reused there at once."""
    return torch.cuda.current_stream(device).cuda_stream if device.type == "cuda" else 0


device_stream_lock = threading.RLock()
"""Held while Warp's current stream of a CUDA device is set to a thread's torch stream. Warp keeps ONE
current stream per device, shared by every thread: two threads setting it at once (a tracking and a
mapping thread) would each run work meant for its stream on the other's, unordered with what it reads
(this was the concurrent mode's illegal memory access on CUDA). wsplat's own launches never use it (each
passes its thread's stream, `launch`); only Warp calls that take no stream (the radix sort) set it, under
this lock."""


@contextlib.contextmanager
def device_stream_of_thread(device):
    """Within it, Warp's current stream of the wp.Device `device` is the calling thread's torch stream, and
    no other thread can change it (`device_stream_lock` is held): for Warp calls that read the device's
    current stream instead of taking one. Nothing is set on the CPU."""
    if not device.is_cuda:
        yield
        return
    with device_stream_lock, wp.ScopedStream(thread_cuda_stream(device), sync_enter=False, sync_exit=False):
        yield


@contextlib.contextmanager
def warp_on_torch_stream(device: torch.device):
    """For code that calls wp.launch (or other Warp functions) itself: within it, Warp's current stream of
    the torch device `device` is torch's current stream of the calling thread, so no extra synchronisation
    is needed. Holds `device_stream_lock` (Warp's stream is device-wide), so keep it short where threads
    run at once; `launch` needs no such scope."""
    if device.type != "cuda":
        yield
        return
    with device_stream_of_thread(warp_device(device)):
        yield


_warp_devices: dict[torch.device, object] = {}


def warp_device(device: torch.device):
    """The wp.Device of a torch device (looked up once per device)."""
    found = _warp_devices.get(device)
    if found is None:
        found = _warp_devices[device] = wp.device_from_torch(device)
    return found
