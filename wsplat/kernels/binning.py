"""Tile binning: emit one (camera-tile key, Gaussian) pair per touched tile, then find per-tile ranges.

Gaussians are first sorted by depth (a float key per camera-Gaussian), and intersections are emitted in
that order; a stable sort by the (camera, tile) key alone then leaves each tile's list front to back.
Two short sorts (32-bit depth over C*N, then ~12-bit tile keys over the intersections) replace gsplat's
single 64-bit sort and need no float-to-bits reinterpretation.
"""

import warp as wp

from .geometry import binning_cutoff, screen_extent
from .projection import tile_box, tile_is_touched


@wp.kernel(enable_backward=False)
def gather_tile_counts(
    sorted_ids: wp.array(dtype=wp.int32),
    tile_counts: wp.array(dtype=wp.int32),
    out_sorted_counts: wp.array(dtype=wp.int32),
):
    """Tile counts in depth order, for the prefix sum that places each Gaussian's intersections."""
    k = wp.tid()
    out_sorted_counts[k] = tile_counts[sorted_ids[k]]


@wp.kernel(enable_backward=False)
def emit_intersections(
    sorted_ids: wp.array(dtype=wp.int32),
    inclusive_offsets: wp.array(dtype=wp.int32),
    means2d: wp.array(dtype=wp.vec2),
    conics: wp.array(dtype=wp.vec3),
    opacities: wp.array(dtype=float),
    num_gaussians: int,
    width: int,
    height: int,
    tiles_x: int,
    tiles_per_camera: int,
    num_keys: int,
    out_keys: wp.array(dtype=wp.int32),
    out_values: wp.array(dtype=wp.int32),
):
    """Write the (camera * tiles + tile, ci) pairs of the k-th Gaussian in depth order."""
    k = wp.tid()
    end = inclusive_offsets[k]
    start = int(0)
    if k > 0:
        start = inclusive_offsets[k - 1]
    if end == start:
        return
    ci = sorted_ids[k]
    c = ci / num_gaussians
    g = ci - c * num_gaussians
    mean2d = means2d[ci]
    conic = conics[ci]
    cutoff = binning_cutoff(opacities[g])
    box = tile_box(mean2d, screen_extent(conic, cutoff), width, height)
    slot = start
    for ty in range(box[1], box[3] + 1):
        for tx in range(box[0], box[2] + 1):
            if slot < end and tile_is_touched(mean2d, conic, cutoff, tx, ty, width, height):
                out_keys[slot] = c * tiles_per_camera + ty * tiles_x + tx
                out_values[slot] = ci
                slot += 1
    # Should projection and emission ever disagree by a rounding, leftover slots get the spare key one
    # past the last tile (sorted last, its range row unused) instead of uninitialised memory.
    while slot < end:
        out_keys[slot] = num_keys
        out_values[slot] = ci
        slot += 1


@wp.func
def find_tile_range(sorted_keys: wp.array(dtype=wp.int32), num_intersections: int, k: int,
                    out_ranges: wp.array2d(dtype=wp.int32)):
    """Writes the start and/or end of the range of key sorted_keys[k] if intersection k begins or ends
    it. The start and end of one tile are found by different threads, so each writes its own column."""
    key = sorted_keys[k]
    if k == 0 or sorted_keys[k - 1] != key:
        out_ranges[key, 0] = k
    if k == num_intersections - 1 or sorted_keys[k + 1] != key:
        out_ranges[key, 1] = k + 1


@wp.kernel(enable_backward=False)
def find_tile_ranges(
    sorted_keys: wp.array(dtype=wp.int32),
    num_intersections: int,
    out_ranges: wp.array2d(dtype=wp.int32),
):
    """[start, end) of each (camera, tile) key in the sorted intersection list (out_ranges zeroed first)."""
    find_tile_range(sorted_keys, num_intersections, wp.tid(), out_ranges)
