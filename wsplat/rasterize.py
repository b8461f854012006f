"""The launch sequence of one render and of its backward, over Warp views of torch-allocated buffers.

Every buffer is a torch tensor sized from the counts of this render (Gaussians, cameras, pixels,
tile-Gaussian intersections) and handed to Warp zero-copy through `wp.from_torch`, so torch's caching
allocator reuses the memory between calls without a device allocation, and a render whose backward is
still pending keeps its own buffers alive (mapping renders several views before one backward).
The only host read is the intersection count that sizes the sort buffers.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import torch
import warp as wp

from . import launcher
from .kernels.binning import emit_intersections, find_tile_ranges, gather_tile_counts
from .kernels.channels import channel_vector
from .kernels.composite import composite_tiles_kernel
from .kernels.composite_backward import composite_tiles_backward_kernel
from .kernels.composite_batched import (composite_tiles_batched_kernel, composite_tiles_culled_kernel,
                                       composite_tiles_warp_backward_kernel)
from .kernels.splat_records import (GRAD_CHANNELS, GRAD_CONIC, GRAD_DEPTH, GRAD_MEAN, GRAD_OPACITY, SplatRecord,
                                    gather_splat_records_kernel)
from .kernels.constants import PIXELS_PER_TILE, TILE_SIZE
from .kernels.projection import project_gaussians, project_gaussians_backward_kernel
from .kernels.visibility import visibility_tiles_kernel

CUDA_REDUCTION_BLOCK = 256
"""Threads per block of the projection backward on CUDA (CPU tile blocks are one thread wide)."""

COMPOSITE_VARIANT = os.environ.get("WSPLAT_COMPOSITE") or None
"""The compositing kernels, or None for each device's default ('warp' on CUDA, 'simple' on the CPU).
'warp': shared-memory batches of tile-ordered records (composite_batched.py), with a backward whose
gradient atomics are summed over each 32-lane warp first and whose registers are capped for occupancy;
the other 'warp_*' names: other forms of it (BATCHED_VARIANTS), kept for comparison; 'simple': each thread reads Gaussians straight
from global memory and adds its own gradients (composite.py, composite_backward.py). All compute the same
images. On the CPU 'simple' is the default because it is the one that runs on several threads: Warp's CPU
tile kernels share one static shared-memory arena, so two of them must never run at once."""

CPU_THREADS = max(1, int(os.environ.get("WSPLAT_CPU_THREADS") or min(os.cpu_count() or 1, 8)))
"""Threads that composite one CPU render together (Warp's CPU kernels run on one thread each): the tiles
are dealt out to them, and each adds its gradients and visibility into its own buffer."""

@dataclass(frozen=True)
class BatchedVariant:
    """How a variant compositing from tile-ordered records runs (composite_batched.py).

    Attributes:
        culled: each warp walks only the records that can reach its own pixels (a 16 x 2 strip, or 8 x 4
            with compact_warps; a ballot per 32 records): the forward is composite_tiles_culled_kernel, the backward culls the same way; else
            the forward is the per-pixel composite_tiles_batched_kernel and the backward walks every record.
        reduction: the backward's warp sum, one of composite_batched.REDUCTIONS.
        backward_min_blocks_per_sm: the backward's __launch_bounds__ occupancy request, in 256-thread blocks'
            worth of threads per SM (0: the compiler's register count).
        forward_min_blocks_per_sm: the same for the forward.
        batch: records per shared-memory batch on CUDA (fewer when records are wide): each batch ends in a
            block-wide barrier, where warps that walked few records wait for the one that walked most.
        block_threads: threads per block on CUDA (a divisor of 256): a tile is 256 / block_threads blocks,
            each loading the tile's records for its own rows; fewer warps wait at each barrier, at the
            price of reading every record once per block.
        max_forward_channels: the batched forward is used up to this many composited channels (wider
            renders composite forward with the simple kernel; the batched backward is used at any width).
        compact_warps: (culled only) each warp composites an 8 x 4 block of its tile instead of a 16 x 2
            strip, so a small Gaussian reaches fewer warps (geometry.tile_pixel_compact).
    """

    culled: bool
    reduction: str = "transposed"
    backward_min_blocks_per_sm: int = 0
    forward_min_blocks_per_sm: int = 0
    batch: int = 256
    block_threads: int = 256
    max_forward_channels: int = 4
    compact_warps: bool = False

    def __post_init__(self) -> None:
        if self.compact_warps and not self.culled:
            raise ValueError("compact_warps needs the culled kernels")
        if self.block_threads != 256 and not self.culled:
            raise ValueError("block_threads other than 256 needs the culled forward (the per-pixel one is built for 256)")


BATCHED_VARIANTS = {
    "warp": BatchedVariant(culled=True, backward_min_blocks_per_sm=3, forward_min_blocks_per_sm=4, batch=1024,
                           max_forward_channels=6, compact_warps=True),
    "warp_strips": BatchedVariant(culled=True, backward_min_blocks_per_sm=3, forward_min_blocks_per_sm=5, batch=1024,
                                  max_forward_channels=6),
    "warp_culled_b256": BatchedVariant(culled=True, backward_min_blocks_per_sm=3, forward_min_blocks_per_sm=6,
                                       max_forward_channels=6),
    "warp_culled_t128": BatchedVariant(culled=True, backward_min_blocks_per_sm=3, forward_min_blocks_per_sm=6,
                                       block_threads=128, max_forward_channels=6),
    "warp_unculled": BatchedVariant(culled=False, backward_min_blocks_per_sm=3),
    "warp_unbounded": BatchedVariant(culled=False),
    "warp_lane0": BatchedVariant(culled=False, reduction="lane0"),
}
"""The variants compositing from tile-ordered records, 'warp' the default on CUDA. On an H100 (2026-12-16,
room scene, fwd+bwd, docs/benchmarks.md) it takes 2.5-3.0 / 5.3-5.7 ms at 1M / 3M against the unculled
kernels' 3.2-3.3 / 8.0-8.1: culling, warps of 8 x 4 pixels, 1024-record batches (fewer barriers for the
warps of a block to wait at) and register caps for occupancy (forward 4, backward 3 blocks per SM).
'warp_strips' is it with 16 x 2 warps (and the forward bound 5), ~6.1 ms at 3M; 'warp_culled_b256' and
'warp_culled_t128' are strip-culled kernels with 256-record batches (and 128-thread blocks), 6.2-7.2 ms at
3M; 'warp_unculled' is the default before culling (commit cd30472), 'warp_unbounded' the one timed at
commit 043e515 (no register caps), 'warp_lane0' the one before it (five shuffles per gradient value).
The converged forward without culling and the vote-skipping backward ('streamlined') measured level or
slower (H200, 2026-12-16) and were removed."""

BOUNDED_BACKWARD_MAX_CHANNELS = 3
"""The backward's occupancy request applies up to this many composited channels: with three features
more (six channels) the capped kernel was level to 2 % slower than the uncapped one (H200, 2026-12-16)."""


def backward_min_blocks(variant: BatchedVariant, num_channels: int) -> int:
    """The variant's occupancy request for the backward (blocks per SM), where it was measured to pay."""
    return variant.backward_min_blocks_per_sm if num_channels <= BOUNDED_BACKWARD_MAX_CHANNELS else 0


CPU_BATCH = 64
"""Records per batch on the CPU, where a block is one thread and each pixel loads its own batches."""

SHARED_BUDGET_BYTES = 46 * 1024
"""Shared memory one tile's batch of records may take; beyond it (many feature channels) the batch
shrinks, and below MIN_BATCH records per batch the simple kernel is used instead."""
MIN_BATCH = 32

MAX_INTERSECTIONS = 2**31 - 1
"""Tile-Gaussian intersections are counted and indexed in int32."""


MIN_INTERSECTIONS_PER_THREAD = 4096
"""A CPU render is split among threads only with at least this many tile-Gaussian intersections a thread
(measured on the 2-core VM: a 20-Gaussian 32 x 32 render took 1.2 ms on one thread and 2.0 ms on two)."""

_launched_once: set = set()
_cpu_pool: ThreadPoolExecutor | None = None


def run_in_parts(kernel, device, parts: int, launch) -> None:
    """launch(part) for part in range(parts), the parts past the first on worker threads (a Warp CPU
    launch releases the GIL while its kernel runs). A kernel's first launch on a device runs its parts
    one after the other, so that its module is loaded there by one thread only (Warp's module loading
    is not thread-safe)."""
    global _cpu_pool
    key = (kernel, str(device))  # Warp devices are not hashable
    if parts == 1 or key not in _launched_once:
        for part in range(parts):
            launch(part)
        _launched_once.add(key)
        return
    if _cpu_pool is None or _cpu_pool._max_workers < parts - 1:
        if _cpu_pool is not None:
            _cpu_pool.shutdown(wait=False)
        _cpu_pool = ThreadPoolExecutor(max_workers=parts - 1, thread_name_prefix="wsplat-cpu")
    futures = [_cpu_pool.submit(launch, part) for part in range(1, parts)]
    try:
        launch(0)
    finally:  # every part has finished writing before anything (an error included) leaves
        for future in futures:
            future.result()


@dataclass
class Scene:
    """Validated, contiguous float32 inputs of one render, all on one device.

    Attributes:
        means: [N, 3] world-frame centres, metres.
        radii: [N] isotropic standard deviations (metres), or None when scales/quats are given.
        scales: [N, 3] standard deviations (metres) along the rotated axes, or None.
        quats: [N, 4] wxyz rotations (not necessarily unit), or None.
        opacities: [N] in [0, 1].
        channels: [N, Ch] colours followed by features.
        camera_from_world: [C, 4, 4] world-to-camera transforms, OpenCV axes.
        intrinsics: [C, 4] (fx, fy, cx, cy) in pixels.
        background: [Ch] value behind the splats (zero for feature channels).
    """

    means: torch.Tensor
    radii: torch.Tensor | None
    scales: torch.Tensor | None
    quats: torch.Tensor | None
    opacities: torch.Tensor
    channels: torch.Tensor
    camera_from_world: torch.Tensor
    intrinsics: torch.Tensor
    background: torch.Tensor
    width: int
    height: int
    near: float
    far: float

    @property
    def num_gaussians(self) -> int:
        return self.means.shape[0]

    @property
    def num_cameras(self) -> int:
        return self.camera_from_world.shape[0]

    @property
    def num_channels(self) -> int:
        return self.channels.shape[1]

    @property
    def isotropic(self) -> bool:
        return self.radii is not None

    @property
    def tiles_x(self) -> int:
        return (self.width + TILE_SIZE - 1) // TILE_SIZE

    @property
    def tiles_per_camera(self) -> int:
        return self.tiles_x * ((self.height + TILE_SIZE - 1) // TILE_SIZE)


@dataclass
class Images:
    """Flattened per-pixel outputs: channels [C*H*W, Ch], depth, alpha [C*H*W]; per-Gaussian visibility
    [C*N] and radii_px [C*N]."""

    channels: torch.Tensor
    depth: torch.Tensor
    alpha: torch.Tensor
    visibility: torch.Tensor
    radii_px: torch.Tensor


@dataclass
class SceneGradients:
    """Gradients of the loss w.r.t. each Scene input (None where the input was None)."""

    means: torch.Tensor
    radii: torch.Tensor | None
    scales: torch.Tensor | None
    quats: torch.Tensor | None
    opacities: torch.Tensor
    channels: torch.Tensor
    camera_from_world: torch.Tensor


_WARP_SCALARS = launcher.WARP_SCALARS
_view = launcher.array_view


class _SortBuffer:
    """What wp.utils.radix_sort_pairs reads of its arrays (device, dtype, size, contiguity, address), for a
    contiguous int32 or float32 torch tensor: a wp.from_torch array costs ~25 us to make, four a render."""

    __slots__ = ("device", "dtype", "size", "ptr", "_tensor")
    is_contiguous = True

    def __init__(self, t: torch.Tensor, device):
        if not t.is_contiguous() or t.dtype not in _WARP_SCALARS:
            raise ValueError(f"sort buffers are contiguous int32 or float32 tensors, got {t.dtype} {tuple(t.stride())}")
        self.device = device
        self.dtype = _WARP_SCALARS[t.dtype]
        self.size = t.numel()
        self.ptr = t.data_ptr()
        self._tensor = t


def _radix_sort_pairs(keys: torch.Tensor, values: torch.Tensor, count: int, device, end_bit: int | None = None) -> None:
    """Sorts keys[:count] and values[:count] by key in place on the current stream (both hold 2 * count)."""
    wp.utils.radix_sort_pairs(_SortBuffer(keys, device), _SortBuffer(values, device), count, 0, end_bit)


def _empty(device: torch.device, *shape, dtype=torch.float32) -> torch.Tensor:
    return torch.empty(shape, dtype=dtype, device=device)


def _zeros(device: torch.device, *shape, dtype=torch.float32) -> torch.Tensor:
    return torch.zeros(shape, dtype=dtype, device=device)


def _carve(flat: torch.Tensor, shapes: list[tuple[int, ...]]) -> list[torch.Tensor]:
    """Consecutive contiguous views of the given shapes over the 1-d tensor `flat` (exactly filled): one
    allocation for buffers that share a lifetime, since a render's host time is mostly small steps."""
    views, start = [], 0
    for shape in shapes:
        size = math.prod(shape)
        views.append(flat[start:start + size].view(shape))
        start += size
    if start != flat.numel():
        raise ValueError(f"_carve: shapes {shapes} hold {start} elements, the buffer {flat.numel()}")
    return views


def _zeros_parts(device: torch.device, shapes: dict[str, tuple[int, ...] | None]) -> dict[str, torch.Tensor | None]:
    """Zeroed float32 tensors of the given shapes (None stays None), carved out of one allocation: one
    fill instead of one per buffer."""
    present = {k: v for k, v in shapes.items() if v is not None}
    flat = torch.zeros(sum(math.prod(v) for v in present.values()), dtype=torch.float32, device=device)
    parts = dict(zip(present, _carve(flat, list(present.values()))))
    return {k: parts.get(k) for k in shapes}


_absent_views: dict[tuple, tuple] = {}


def _absent_view(like: torch.Tensor, cols: int, dtype) -> wp.array:
    """The kernel argument of an absent optional input: an empty array of the kernel's type on like's
    device, made once per device and type (no kernel reads it, and a CUDA allocation per render costs)."""
    key = (like.device, cols, dtype)
    entry = _absent_views.get(key)
    if entry is None:
        empty = like.new_empty((0, cols) if cols > 1 else (0,))
        entry = _absent_views[key] = (_view(empty, dtype), empty)
    return entry[0]


class Rasterization:
    """One render: runs the forward launches, records the backward on a wp.Tape, and runs it on demand."""

    def __init__(self, scene: Scene, *, visibility_only: bool = False):
        self.scene = scene
        #: Only the per-Gaussian visibility and radii (forward_visibility): no records, no images, no tape.
        self.visibility_only = visibility_only
        self.device = scene.means.device
        self.tape = wp.Tape()
        self._channel_type = channel_vector(scene.num_channels)
        self._wp_device = launcher.warp_device(self.device)
        self._views: dict = {}
        self.num_intersections = 0

    def _view(self, t: torch.Tensor, dtype=None):
        """The kernel-argument view of one of this render's tensors, made once: a render passes ~70
        views to its launches, many of the same buffers, and each from_torch costs microseconds."""
        # The tensor's own dtype too: carved buffers are viewed both as int32 and as float32.
        key = (t.data_ptr(), t.dtype, tuple(t.shape), t.stride(), dtype)
        entry = self._views.get(key)
        if entry is None:
            # Holds t, so that its address is not reused, and its storage's address, for _forget.
            storage = t.untyped_storage().data_ptr() if t.numel() else None
            entry = self._views[key] = (_view(t, dtype), t, storage)
        return entry[0]

    def _forget(self, tensors: list[torch.Tensor | None]) -> None:
        """Drops the cached views of these tensors and of slices of them (they keep their memory alive),
        so that each is freed when nothing else holds it."""
        storages = {t.untyped_storage().data_ptr() for t in tensors if t is not None and t.numel()}
        if storages:
            self._views = {key: entry for key, entry in self._views.items() if entry[2] not in storages}

    def _optional(self, t: torch.Tensor | None, like: torch.Tensor, cols: int, dtype):
        if t is None:
            return _absent_view(like, cols, dtype)
        return self._view(t, dtype)

    # ----------------------------------------------------------------------------------------------
    # forward
    def forward(self) -> Images:
        """Projects, bins, sorts and composites; returns the flattened images."""
        s = self.scene
        dev = self.device
        cn = s.num_cameras * s.num_gaussians
        # The projection is launched first, with only what it needs: every buffer made before it is host
        # time during which the GPU idles (a timed render starts on an idle GPU), while everything made
        # after it overlaps the projection and the depth sort.
        self.views = self._scene_views()
        self._allocate_projection()
        if cn > 0:
            self._project()
        images = self._allocate_images()
        if cn > 0:
            self._bin_and_sort()
        if self.num_intersections == 0:  # a scene that reaches nothing composites empty lists
            self.sorted_ids = _zeros(dev, 0, dtype=torch.int32)
            self.records = _empty(dev, 0, 8)
            self.record_channels = _empty(dev, 0, s.num_channels)
        self._composite(images)
        self.images = images
        # Only what the backward reads stays alive while it is pending (mapping keeps several renders):
        # the sort and scan buffers, the sorted keys and the per-Gaussian records go, with their cached views.
        self._forget([self.__dict__.pop(name, None)
                      for name in ("sort_depths", "sort_ids", "scan_buffers", "gaussian_records", "sorted_keys")])
        # The tape replays in reverse: projection first here, so its backward runs after compositing's.
        self.tape.record_func(self._backward_projection, [])
        self.tape.record_func(self._backward_composite, [])
        return images

    def forward_visibility(self) -> tuple[torch.Tensor, torch.Tensor]:
        """Projects, bins and sorts as forward() does, then only the visibility walk (kernels/visibility.py).

        Returns:
            (visibility [C*N] float32, each Gaussian's largest blend weight per camera; radii_px [C*N] int32).
        """
        s = self.scene
        self.views = self._scene_views()
        self._allocate_projection()
        if s.num_cameras * s.num_gaussians > 0:
            self._project()
        visibility = self._allocate_ranges_and_visibility()
        if s.num_cameras * s.num_gaussians > 0:
            self._bin_and_sort()
        if self.num_intersections > 0:
            self._simple_launch_into_visibility(
                visibility_tiles_kernel,
                [self._view(self.ranges), self._view(self.sorted_ids), self._view(self.means2d, dtype=wp.vec2),
                 self._view(self.conics, dtype=wp.vec3), self.views["opacities"], s.num_gaussians, s.width, s.height,
                 s.tiles_x, s.tiles_per_camera],
                [], visibility)
        return visibility, self.radii_px

    def _allocate_projection(self) -> None:
        """The projection's outputs, uninitialised: project_gaussians writes every element of them."""
        dev = self.device
        cn = self.scene.num_cameras * self.scene.num_gaussians
        # One allocation for the three that live until the backward (host time per allocation counts);
        # means2d first, so that its 8-byte rows stay 8-byte aligned.
        self.means2d, self.conics, self.depths = _carve(_empty(dev, 6 * cn), [(cn, 2), (cn, 3), (cn,)])
        self.gaussian_records = _empty(dev, cn, 8)  # written where a Gaussian touches a tile; read only there
        self.radii_px = _empty(dev, cn, dtype=torch.int32)
        self.tile_counts = _empty(dev, cn, dtype=torch.int32)

    def _allocate_ranges_and_visibility(self) -> torch.Tensor:
        """The tile ranges (zeroed: a tile no Gaussian reaches keeps an empty range) and the per-Gaussian
        visibility [C*N] (zeroed: a running max); returns the visibility."""
        s = self.scene
        cn = s.num_cameras * s.num_gaussians
        # One spare row past the last tile: the key of emission slots left unfilled (see binning.py).
        # The ranges and the visibility share one zero-filled block (zero bits are 0.0 too): one fill.
        range_rows = s.num_cameras * s.tiles_per_camera + 1
        zeroed = _zeros(self.device, 2 * range_rows + cn, dtype=torch.int32)
        self.ranges = zeroed[:2 * range_rows].view(range_rows, 2)
        return zeroed[2 * range_rows:].view(torch.float32)

    def _allocate_images(self) -> Images:
        """The output images and per-pixel state, and the tile ranges (zeroed: a tile no Gaussian reaches
        keeps an empty range)."""
        s = self.scene
        dev = self.device
        pixels = s.num_cameras * s.height * s.width
        visibility = self._allocate_ranges_and_visibility()
        per_pixel = _empty(dev, 2 * pixels, dtype=torch.int32)  # the backward reads both: one allocation
        self.final_transmittance = per_pixel[:pixels].view(torch.float32)
        self.last_index = per_pixel[pixels:]
        return Images(
            channels=_empty(dev, pixels, s.num_channels),
            depth=_empty(dev, pixels),
            alpha=_empty(dev, pixels),
            visibility=visibility,
            radii_px=self.radii_px,
        )

    def _scene_views(self) -> dict[str, wp.array]:
        s = self.scene
        return dict(
            means=self._view(s.means, dtype=wp.vec3),
            radii=self._optional(s.radii, s.means, 1, wp.float32),
            scales=self._optional(s.scales, s.means, 3, wp.vec3),
            quats=self._optional(s.quats, s.means, 4, wp.vec4),
            opacities=self._view(s.opacities),
            channels=self._view(s.channels, dtype=self._channel_type),
            camera_from_world=self._view(s.camera_from_world, dtype=wp.mat44),
            intrinsics=self._view(s.intrinsics, dtype=wp.vec4),
            background=self._view(s.background.reshape(1, -1), dtype=self._channel_type),
        )

    def _project(self) -> None:
        s = self.scene
        v = self.views
        cn = s.num_cameras * s.num_gaussians
        # The radix sort needs room for twice the count in keys and values.
        sort_buffers = _empty(self.device, 4 * cn, dtype=torch.int32)  # forward-only, both: one allocation
        self.sort_depths = sort_buffers[:2 * cn].view(torch.float32)
        self.sort_ids = sort_buffers[2 * cn:]
        launcher.launch(
            project_gaussians,
            (s.num_cameras, s.num_gaussians),
            [
                v["means"], v["radii"], v["scales"], v["quats"], v["opacities"],
                self._view(s.channels), v["camera_from_world"], v["intrinsics"],
                s.num_gaussians, int(s.isotropic), s.width, s.height, s.near, s.far,
            ],
            [
                self._view(self.means2d, dtype=wp.vec2), self._view(self.conics, dtype=wp.vec3),
                self._view(self.depths), self._view(self.radii_px), self._view(self.tile_counts),
                self._view(self.sort_depths), self._view(self.sort_ids),
                self._view(self.gaussian_records, SplatRecord),
            ],
            self._wp_device,
        )

    def _bin_and_sort(self) -> None:
        s = self.scene
        dev = self.device
        cn = s.num_cameras * s.num_gaussians
        _radix_sort_pairs(self.sort_depths, self.sort_ids, cn, self._wp_device)
        depth_order = self._view(self.sort_ids[:cn])
        # Forward-only (forgotten at the end of the forward, with the sort buffers).
        self.scan_buffers = _empty(dev, 2 * cn, dtype=torch.int32)
        sorted_counts, offsets = _carve(self.scan_buffers, [(cn,), (cn,)])
        launcher.launch(gather_tile_counts, (cn,), [depth_order, self._view(self.tile_counts)],
                        [self._view(sorted_counts)], self._wp_device)
        # torch's scan: stream-ordered through its caching allocator (Warp's allocates a temporary per call).
        # Issued before the host read below, so the GPU scans while the host waits.
        torch.cumsum(sorted_counts, 0, dtype=torch.int32, out=offsets)
        # The one host read of a render: the intersection count that sizes the sort buffers, summed in
        # int64 so that an overflowing int32 scan is caught rather than wrapped.
        total = int(self.tile_counts.sum(dtype=torch.int64).item())
        if total >= MAX_INTERSECTIONS:
            raise ValueError(f"{total} tile-Gaussian intersections exceed the renderer's limit of {MAX_INTERSECTIONS}; "
                             "render fewer or smaller Gaussians, or a smaller image")
        self.num_intersections = total
        if total == 0:
            return
        keys = _empty(dev, 2 * total, dtype=torch.int32)
        values = _empty(dev, 2 * total, dtype=torch.int32)
        launcher.launch(
            emit_intersections,
            (cn,),
            [depth_order, self._view(offsets), self._view(self.means2d, dtype=wp.vec2),
                    self._view(self.conics, dtype=wp.vec3), self.views["opacities"], s.num_gaussians,
                    s.width, s.height, s.tiles_x, s.tiles_per_camera, s.num_cameras * s.tiles_per_camera],
            [self._view(keys), self._view(values)],
            self._wp_device,
        )
        key_bits = max(1, int(s.num_cameras * s.tiles_per_camera).bit_length())  # spare key included
        _radix_sort_pairs(keys, values, total, self._wp_device, key_bits)
        self.sorted_ids = values[:total]
        self.sorted_keys = keys  # forward-only: forgotten at the end of the forward
        if not self.visibility_only and self._variant() in BATCHED_VARIANTS:
            self._gather_records(keys, total)  # finds the tile ranges too
        else:
            launcher.launch(find_tile_ranges, (total,), [self._view(keys), total], [self._view(self.ranges)],
                            self._wp_device)

    def _gather_records(self, sorted_keys: torch.Tensor, total: int) -> None:
        s = self.scene
        self.records = _empty(self.device, total, 8)
        self.record_channels = _empty(self.device, total, s.num_channels)
        launcher.launch(
            gather_splat_records_kernel(s.num_channels),
            (total,),
            [self._view(sorted_keys), self._view(self.sorted_ids), self._view(self.gaussian_records, SplatRecord),
                    self.views["channels"], s.num_gaussians, total],
            [self._view(self.records, SplatRecord), self._view(self.record_channels, self._channel_type),
             self._view(self.ranges)],
            self._wp_device,
        )

    def _geometry_views(self) -> list:
        return [
            self._view(self.ranges), self._view(self.sorted_ids),
            self._view(self.means2d, dtype=wp.vec2), self._view(self.conics, dtype=wp.vec3),
            self._view(self.depths), self.views["opacities"], self.views["channels"], self.views["background"],
        ]

    def _batched_views(self) -> list:
        return [self._view(self.ranges), self._view(self.sorted_ids), self._view(self.records, SplatRecord),
                self._view(self.record_channels, self._channel_type), self.views["background"]]

    def _tiled_launch(self, kernel, inputs: list, outputs: list) -> None:
        """On CUDA 256 / block_threads blocks per tile (the variant's); on the CPU, blocks of one thread, one per pixel."""
        s = self.scene
        cuda = self.device.type == "cuda"
        threads = self._variant_settings().block_threads if cuda else 1
        blocks = s.num_cameras * s.tiles_per_camera * (PIXELS_PER_TILE // threads)
        launcher.launch(kernel, (blocks,), inputs, outputs, self._wp_device, block_dim=threads, tiled=True)

    def _batch_size(self) -> int:
        """Records per shared-memory batch: a block's worth, or fewer when records are wide."""
        record_bytes = 4 * (8 + self.scene.num_channels)
        full = self._variant_settings().batch if self.device.type == "cuda" else CPU_BATCH
        fitting = SHARED_BUDGET_BYTES // record_bytes // MIN_BATCH * MIN_BATCH
        return min(full, fitting)

    @staticmethod
    def _variant_settings() -> BatchedVariant:
        """The configured batched variant's settings ('warp''s when none or 'simple' is configured)."""
        return BATCHED_VARIANTS.get(COMPOSITE_VARIANT or "warp", BATCHED_VARIANTS["warp"])

    def _variant(self) -> str:
        """The compositing variant for this render: the configured one (or the device's default), unless
        records are too wide for the batched kernels."""
        variant = COMPOSITE_VARIANT or ("warp" if self.device.type == "cuda" else "simple")
        if variant != "simple" and variant not in BATCHED_VARIANTS:
            raise ValueError(f"WSPLAT_COMPOSITE / rasterize.COMPOSITE_VARIANT: unknown compositing variant "
                             f"{variant!r}; one of {['simple', *BATCHED_VARIANTS]}")
        if variant in BATCHED_VARIANTS and self._batch_size() < MIN_BATCH:
            return "simple"
        return variant

    def _tile_parts(self) -> int:
        """How many launches (one per CPU thread) share the tiles of a simple-kernel composite: one on
        CUDA, and on the CPU one per MIN_INTERSECTIONS_PER_THREAD intersections up to CPU_THREADS (a
        thread hand-off costs more than compositing a tiny render)."""
        if self.device.type == "cuda":
            return 1
        by_work = self.num_intersections // MIN_INTERSECTIONS_PER_THREAD
        return max(1, min(CPU_THREADS, by_work, self.scene.num_cameras * self.scene.tiles_per_camera))

    def _simple_launch(self, kernel, inputs: list, outputs_of_part) -> None:
        """Launches a simple compositing kernel over the tiles, split among CPU threads: part p takes
        every parts-th tile from p, with outputs_of_part(p) (each part accumulates into its own buffers)."""
        s = self.scene
        tiles = s.num_cameras * s.tiles_per_camera
        parts = self._tile_parts()
        outputs = [outputs_of_part(part) for part in range(parts)]  # views made here, not on the workers

        def launch(part: int) -> None:
            launcher.launch(kernel, ((tiles - part + parts - 1) // parts, PIXELS_PER_TILE), [*inputs, part, parts],
                            outputs[part], self._wp_device, slot=part)

        run_in_parts(kernel, self._wp_device, parts, launch)

    def _composite(self, images: Images) -> None:
        s = self.scene
        outputs = [
            self._view(images.channels, self._channel_type), self._view(images.depth), self._view(images.alpha),
            self._view(self.final_transmittance), self._view(self.last_index), self._view(images.visibility),
        ]
        variant = BATCHED_VARIANTS.get(self._variant())
        if variant is not None and s.num_channels <= variant.max_forward_channels:
            if variant.culled:
                kernel = composite_tiles_culled_kernel(s.num_channels, self._batch_size(),
                                                       variant.forward_min_blocks_per_sm, variant.block_threads,
                                                       variant.compact_warps)
            else:
                kernel = composite_tiles_batched_kernel(s.num_channels, self._batch_size(),
                                                        variant.forward_min_blocks_per_sm)
            self._tiled_launch(kernel,
                               [*self._batched_views(), s.width, s.height, s.tiles_x, s.tiles_per_camera], outputs)
            return
        self._simple_launch_into_visibility(
            composite_tiles_kernel(s.num_channels),
            [*self._geometry_views(), s.num_gaussians, s.width, s.height, s.tiles_x, s.tiles_per_camera],
            outputs[:-1], images.visibility)

    def _simple_launch_into_visibility(self, kernel, inputs: list, outputs: list, visibility: torch.Tensor) -> None:
        """_simple_launch of a kernel whose last output is the visibility running max: parts past the first
        keep their own zeroed visibility (CPU threads must not race on it), maxed into `visibility` after."""
        parts = [visibility] + [torch.zeros_like(visibility) for _ in range(self._tile_parts() - 1)]
        self._simple_launch(kernel, inputs, lambda part: [*outputs, self._view(parts[part])])
        for extra in parts[1:]:
            torch.maximum(visibility, extra, out=visibility)

    # ----------------------------------------------------------------------------------------------
    # backward
    def backward(self, adj_channels: torch.Tensor, adj_depth: torch.Tensor, adj_alpha: torch.Tensor, *,
                 geometry: bool = True, camera: bool = True, appearance: bool = True) -> SceneGradients:
        """Gradients of the inputs given those of the flattened images ([C*H*W, Ch], [C*H*W], [C*H*W]).

        What is not asked for may be returned as zeros: with geometry=False the Gaussians' means, radii,
        scales and quaternions, with camera=False camera_from_world (the projection backward then skips
        its block-wide camera reduction), with both False the projection backward is skipped. With
        appearance=False (only the geometry or the camera needs gradients, as in tracking) the opacity and
        channel gradients, which saves the compositing backward a third of its reductions.
        """
        self.adj_images = (adj_channels.contiguous(), adj_depth.contiguous(), adj_alpha.contiguous())
        self.need_geometry = geometry
        self.need_camera = camera
        self.need_appearance = appearance
        self.tape.backward()
        self.tape.reset()
        return self.gradients

    def _backward_composite(self) -> None:
        s = self.scene
        # One gradient row per (camera, Gaussian), the adjoint of its record (splat_records.GRAD_*).
        rows = _zeros(self.device, s.num_cameras * s.num_gaussians, GRAD_CHANNELS + s.num_channels)
        self.adj_means2d = rows[:, GRAD_MEAN:GRAD_MEAN + 2]
        self.adj_conics = rows[:, GRAD_CONIC:GRAD_CONIC + 3]
        self.adj_depths = rows[:, GRAD_DEPTH]
        self._launch_composite_backward(rows)
        # Opacity and channels are shared by the cameras: their gradient is the sum over cameras.
        per_camera = rows.view(s.num_cameras, s.num_gaussians, rows.shape[1])
        self.adj_opacities = per_camera[0, :, GRAD_OPACITY] if s.num_cameras == 1 else per_camera[..., GRAD_OPACITY].sum(0)
        self.adj_channels = (per_camera[0, :, GRAD_CHANNELS:] if s.num_cameras == 1
                             else per_camera[..., GRAD_CHANNELS:].sum(0))

    def _launch_composite_backward(self, rows: torch.Tensor) -> None:
        s = self.scene
        adj_c, adj_d, adj_a = self.adj_images
        pixel_adjoints = [self._view(self.final_transmittance), self._view(self.last_index),
                          self._view(adj_c, self._channel_type), self._view(adj_d), self._view(adj_a)]
        tiling = [s.num_gaussians, s.width, s.height, s.tiles_x, s.tiles_per_camera]
        variant = BATCHED_VARIANTS.get(self._variant())
        if variant is not None:
            kernel = composite_tiles_warp_backward_kernel(s.num_channels, self._batch_size(), variant.reduction,
                                                          self.need_appearance,
                                                          backward_min_blocks(variant, s.num_channels), variant.culled,
                                                          variant.block_threads, variant.compact_warps)
            self._tiled_launch(kernel, [*self._batched_views(), *pixel_adjoints, *tiling], [self._view(rows)])
            return
        # Parts past the first add into rows of their own, summed after: CPU atomics are plain adds.
        part_rows = [rows] + [torch.zeros_like(rows) for _ in range(self._tile_parts() - 1)]
        self._simple_launch(composite_tiles_backward_kernel(s.num_channels),
                            [*self._geometry_views(), *pixel_adjoints, *tiling],
                            lambda part: [self._view(part_rows[part])])
        for extra in part_rows[1:]:
            rows += extra

    def _backward_projection(self) -> None:
        s = self.scene
        dev = self.device
        n = s.num_gaussians
        geometry = _zeros_parts(dev, dict(
            means=(n, 3),
            radii=(n,) if s.radii is not None else None,
            scales=(n, 3) if s.scales is not None else None,
            quats=(n, 4) if s.quats is not None else None,
            camera_from_world=(s.num_cameras, 4, 4),
        ))
        grads = SceneGradients(opacities=self.adj_opacities, channels=self.adj_channels, **geometry)
        self.gradients = grads
        if n == 0 or not (self.need_geometry or self.need_camera):
            return
        block = CUDA_REDUCTION_BLOCK if dev.type == "cuda" else 1
        v = self.views
        launcher.launch(
            project_gaussians_backward_kernel(self.need_camera, self.need_geometry),
            (s.num_cameras, (n + block - 1) // block),
            [
                v["means"], v["radii"], v["scales"], v["quats"], v["camera_from_world"], v["intrinsics"],
                self._view(self.tile_counts), self._view(self.conics, dtype=wp.vec3),
                self._view(self.adj_means2d, dtype=wp.vec2), self._view(self.adj_conics, dtype=wp.vec3),
                self._view(self.adj_depths), n, int(s.isotropic), s.width, s.height,
            ],
            [
                self._view(grads.means, dtype=wp.vec3), self._optional(grads.radii, grads.means, 1, wp.float32),
                self._optional(grads.scales, grads.means, 3, wp.vec3), self._optional(grads.quats, grads.means, 4, wp.vec4),
                self._view(grads.camera_from_world, dtype=wp.mat44),
            ],
            self._wp_device,
            block_dim=block,
            tiled=True,
        )
