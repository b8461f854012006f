"""Per-intersection copies of what compositing reads, laid out in tile order for block-wide loads."""

import functools
from typing import Any

import warp as wp

from .binning import find_tile_range
from .channels import channel_vector
from .record import SplatRecord


@functools.cache
def gather_splat_records_kernel(num_channels: int) -> wp.Kernel:
    """Kernel copying each sorted intersection's record (the projection's, per camera and Gaussian) and
    channels next to its neighbours, and finding the tile ranges on the way (binning.find_tile_range:
    one launch less per render)."""
    Channels = channel_vector(num_channels)

    def gather_splat_records(
        sorted_keys: wp.array(dtype=wp.int32),
        sorted_ids: wp.array(dtype=wp.int32),
        gaussian_records: wp.array(dtype=SplatRecord),
        channels: wp.array(dtype=Channels),
        num_gaussians: int,
        num_intersections: int,
        out_records: wp.array(dtype=SplatRecord),
        out_channels: wp.array(dtype=Channels),
        out_ranges: wp.array2d(dtype=wp.int32),
    ):
        k = wp.tid()
        find_tile_range(sorted_keys, num_intersections, k, out_ranges)
        ci = sorted_ids[k]
        out_records[k] = gaussian_records[ci]  # written by the projection, id included
        out_channels[k] = channels[ci % num_gaussians]

    return wp.kernel(gather_splat_records, enable_backward=False, module="unique")


GRAD_MEAN = wp.constant(0)
"""Columns of a gradient row, the adjoint of one (camera, Gaussian)'s record: mean x, y (0, 1), conic
a, b, c (2-4), depth (5), opacity (6), then the channels (7 on). The compositing backward adds into rows
[C*N, GRAD_CHANNELS + Ch]; one row's columns are adjacent, so a warp adds a whole row with one atomic
instruction (warp_reduce.transposed_sum_snippet). The geometric columns come first, so a backward that
needs no opacity or channel gradient (tracking) adds just the first GRAD_GEOMETRY columns."""
GRAD_CONIC = wp.constant(2)
GRAD_DEPTH = wp.constant(5)
GRAD_GEOMETRY = 6
GRAD_OPACITY = wp.constant(6)
GRAD_CHANNELS = wp.constant(7)


@wp.func
def add_gradient_row(rows: wp.array2d(dtype=float), row: int, adj_mean: wp.vec2, adj_conic: wp.vec3,
                     adj_opacity: float, adj_depth: float, adj_channels: Any):
    """Adds one (camera, Gaussian)'s record adjoint to its gradient row, one atomic per column (the
    per-thread form; composite_batched.record_gradient_adder sums over a warp first)."""
    wp.atomic_add(rows, row, GRAD_MEAN, adj_mean[0])
    wp.atomic_add(rows, row, GRAD_MEAN + 1, adj_mean[1])
    wp.atomic_add(rows, row, GRAD_CONIC, adj_conic[0])
    wp.atomic_add(rows, row, GRAD_CONIC + 1, adj_conic[1])
    wp.atomic_add(rows, row, GRAD_CONIC + 2, adj_conic[2])
    wp.atomic_add(rows, row, GRAD_DEPTH, adj_depth)
    wp.atomic_add(rows, row, GRAD_OPACITY, adj_opacity)
    for q in range(len(adj_channels)):
        wp.atomic_add(rows, row, GRAD_CHANNELS + q, adj_channels[q])
