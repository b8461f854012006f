"""Per-intersection copies of what compositing reads, laid out in tile order for block-wide loads."""

import functools

import warp as wp

from .binning import find_tile_range
from .channels import channel_vector
from .warp_reduce import int_bits_as_float

SplatRecord = wp.types.vector(length=8, dtype=wp.float32)
"""(mean x, mean y, conic a, conic b, conic c, opacity, depth, id): 32 bytes, one aligned load. The id is
the (camera, Gaussian) row C*n + g as int bits (warp_reduce.int_bits_as_float; read back with
float_bits_as_int), so compositing finds a record's gradient row without a second, dependent load."""
RECORD_ID = wp.constant(7)


@functools.cache
def gather_splat_records_kernel(num_channels: int) -> wp.Kernel:
    """Kernel copying each sorted intersection's record and channels next to its neighbours, and finding
    the tile ranges on the way (binning.find_tile_range: one launch less per render)."""
    Channels = channel_vector(num_channels)

    def gather_splat_records(
        sorted_keys: wp.array(dtype=wp.int32),
        sorted_ids: wp.array(dtype=wp.int32),
        means2d: wp.array(dtype=wp.vec2),
        conics: wp.array(dtype=wp.vec3),
        depths: wp.array(dtype=float),
        opacities: wp.array(dtype=float),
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
        g = ci % num_gaussians
        m = means2d[ci]
        q = conics[ci]
        out_records[k] = SplatRecord(m[0], m[1], q[0], q[1], q[2], opacities[g], depths[ci], int_bits_as_float(ci))
        out_channels[k] = channels[g]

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
