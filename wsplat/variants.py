"""Which compositing kernels a render runs, and how they are launched: the variant policy.

Two families compute the same images and gradients. 'culled' (the CUDA default; 'warp' is its old name,
still accepted): records gathered into tile order, loaded in shared-memory batches, each warp of 32
threads culling the batch to the records that can reach its own pixels, walking only those, and summing
its gradients over its lanes before one atomic (kernels/composite_batched.py).
'simple' (the CPU default): each thread reads the Gaussians straight from global memory and adds its own
gradients (kernels/composite.py, composite_backward.py); it is the CPU default because it is the one that
runs on several threads (Warp's CPU tile kernels share one static shared-memory arena, so two of them
must never run at once). How the variants measured, and the forms they replaced, is in docs/benchmarks.md.
"""

from __future__ import annotations

from dataclasses import dataclass

from .kernels.constants import PIXELS_PER_TILE


@dataclass(frozen=True)
class BatchedVariant:
    """How the batched kernels run on CUDA (kernels/composite_batched.py).

    Attributes:
        backward_min_blocks_per_sm: the backward's __launch_bounds__ occupancy request, in 256-thread
            blocks' worth of threads per SM (0: the compiler's register count).
        forward_min_blocks_per_sm: the same for the forward.
        batch: records per shared-memory batch (fewer when records are wide): each batch ends in a
            block-wide barrier, where warps that walked few records wait for the one that walked most.
        block_threads: threads per block (a divisor of 256): a tile is 256 / block_threads blocks, each
            loading the tile's records for its own rows.
        max_forward_channels: the batched forward is used up to this many composited channels (wider
            renders composite forward with the simple kernel; the batched backward is used at any width).
        compact_warps: each warp composites an 8 x 4 block of its tile instead of a 16 x 2 strip, so a
            small Gaussian reaches fewer warps.
    """

    backward_min_blocks_per_sm: int = 0
    forward_min_blocks_per_sm: int = 0
    batch: int = 256
    block_threads: int = 256
    max_forward_channels: int = 4
    compact_warps: bool = False

    def __post_init__(self) -> None:
        if self.block_threads <= 0 or PIXELS_PER_TILE % self.block_threads:
            raise ValueError(f"block_threads must divide {PIXELS_PER_TILE}, got {self.block_threads}")


CULLED = "culled"

BATCHED_VARIANTS = {
    CULLED: BatchedVariant(backward_min_blocks_per_sm=3, forward_min_blocks_per_sm=4, batch=1024,
                           max_forward_channels=6, compact_warps=True),
}
"""The batched variants by name ('culled' the default on CUDA): 1024-record batches (fewer barriers to
wait at), 8 x 4-pixel warps and register caps for occupancy (forward 4, backward 3 blocks per SM), each
measured to pay on an H100 (docs/benchmarks.md)."""

SIMPLE = "simple"
COMPOSITE_VARIANTS = (SIMPLE, *BATCHED_VARIANTS)
"""Every variant the `composite` setting names."""

COMPOSITE_ALIASES = {"warp": CULLED}
"""Old names the `composite` setting still accepts: 'culled' was called 'warp' until issue 36."""

BOUNDED_BACKWARD_MAX_CHANNELS = 3
"""The backward's occupancy request applies up to this many composited channels: with three features
more (six channels) the capped kernel measured level to 2 % slower than the uncapped one."""

CPU_BATCH = 64
"""Records per batch on the CPU, where a block is one thread and each pixel loads its own batches."""

SHARED_BUDGET_BYTES = 46 * 1024
"""Shared memory one tile's batch of records may take; beyond it (many feature channels) the batch
shrinks, and below MIN_BATCH records per batch the simple kernels are used instead."""
MIN_BATCH = 32

MIN_INTERSECTIONS_PER_THREAD = 4096
"""A CPU render is split among threads only with at least this many tile-Gaussian intersections a thread
(on the 2-core VM a 20-Gaussian 32 x 32 render took 1.2 ms on one thread and 2.0 ms on two)."""


def backward_min_blocks(variant: BatchedVariant, num_channels: int) -> int:
    """The variant's occupancy request for the backward (blocks per SM), where it was measured to pay."""
    return variant.backward_min_blocks_per_sm if num_channels <= BOUNDED_BACKWARD_MAX_CHANNELS else 0


@dataclass(frozen=True)
class CompositePlan:
    """How one render composites.

    Attributes:
        variant: the batched variant's settings, or None for the simple kernels.
        batch: records per shared-memory batch (batched kernels only).
        batched_forward: the forward too runs batched (else only the backward does).
        block_threads: threads per block of a batched launch (1 on the CPU: one pixel a block).
    """

    variant: BatchedVariant | None
    batch: int = 0
    batched_forward: bool = False
    block_threads: int = 1

    @property
    def batched(self) -> bool:
        return self.variant is not None


def plan_composite(configured: str | None, cuda: bool, num_channels: int) -> CompositePlan:
    """The plan for a render of `num_channels` channels on CUDA or the CPU, for the configured variant
    name (None: the device's default). Records too wide for a batch of MIN_BATCH fall back to the simple
    kernels."""
    name = COMPOSITE_ALIASES.get(configured, configured) or (CULLED if cuda else SIMPLE)
    if name not in COMPOSITE_VARIANTS:
        raise ValueError(f"unknown compositing variant {name!r}; one of {list(COMPOSITE_VARIANTS)}")
    if name == SIMPLE:
        return CompositePlan(None)
    variant = BATCHED_VARIANTS[name]
    record_bytes = 4 * (8 + num_channels)
    fitting = SHARED_BUDGET_BYTES // record_bytes // MIN_BATCH * MIN_BATCH
    batch = min(variant.batch if cuda else CPU_BATCH, fitting)
    if batch < MIN_BATCH:
        return CompositePlan(None)
    return CompositePlan(variant, batch, num_channels <= variant.max_forward_channels,
                         variant.block_threads if cuda else 1)


def cpu_tile_parts(num_intersections: int, num_tiles: int, cpu_threads: int) -> int:
    """How many CPU threads share the tiles of a simple-kernel composite: one per
    MIN_INTERSECTIONS_PER_THREAD intersections, up to `cpu_threads` (a thread hand-off costs more than
    compositing a tiny render)."""
    return max(1, min(cpu_threads, num_intersections // MIN_INTERSECTIONS_PER_THREAD, num_tiles))
