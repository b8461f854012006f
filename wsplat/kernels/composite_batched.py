"""Compositing with block-wide batches in shared memory (the CUDA-fast form of composite.py).

The threads of a tile's block load the next batch of records of the tile's depth-sorted list together
(contiguous, coalesced: records were gathered into tile order), then every thread walks the batch from
shared memory: one global-memory round trip per batch instead of two dependent ones per Gaussian. Each
warp walks only the batch's records that can reach its own pixels (culling), and sums its gradients over
its lanes before adding them. The step at each record is blend.py's, as in composite.py.
On the CPU a block is one thread (and a warp one lane), so the same code runs with each pixel loading its
own batches.
"""

import functools

import warp as wp

from .channels import channel_vector
from .blend import alpha_adjoint, blend_step, is_saturated, reached_alpha, seen_through, splat_adjoint, unblend
from .constants import PIXELS_PER_TILE
from .geometry import binning_cutoff, quadratic_form, rect_minimum, tile_pixel, tile_pixel_compact
from .record import RECORD_ID, SplatRecord
from .splat_records import GRAD_CHANNELS, GRAD_DEPTH, GRAD_GEOMETRY, GRAD_OPACITY
from .warp_reduce import (atomic_max_nonnegative, block_any, clear_bit, float_bits_as_int, highest_set_bit,
                          lowest_set_bit, transposed_sum_snippet, warp_any, warp_ballot, warp_lane, warp_max_int,
                          warp_max_nonnegative, warp_min_int, warp_width)


@wp.func
def record_s(r: SplatRecord, fx: float, fy: float) -> float:
    """Mahalanobis half-square of the pixel centre (fx, fy) under record r."""
    return quadratic_form(wp.vec3(r[2], r[3], r[4]), fx - r[0], fy - r[1])


@wp.func
def record_touches_rect(r: SplatRecord, x0: float, x1: float, y0: float, y1: float) -> int:
    """1 if record r can reach a pixel centre of [x0, x1] x [y0, y1]: binning's exact ellipse-rectangle test
    (geometry.rect_minimum against the opacity-aware cutoff with its slack), so it never drops a record a
    pixel of the rectangle composites."""
    cutoff = binning_cutoff(r[5])
    if cutoff > 0.0:
        if rect_minimum(wp.vec3(r[2], r[3], r[4]), wp.vec2(r[0], r[1]), x0, x1, y0, y1) <= cutoff:
            return 1
    return 0


@wp.func
def warp_pixel_rect(px: int, py: int) -> wp.vec4:
    """(x0, x1, y0, y1): the pixel-centre rectangle spanned by the warp's lanes (a 16 x 2 strip or an 8 x 4
    block of a tile on CUDA, the lane's own pixel on the CPU). Every lane of the warp must call it."""
    return wp.vec4(float(warp_min_int(px)), float(warp_max_int(px)), float(warp_min_int(py)), float(warp_max_int(py)))


@wp.func
def chunk_mask(mine: SplatRecord, valid: bool, rect: wp.vec4) -> int:
    """The warp's culling mask for a chunk of 32 records: bit i set where lane i's record `mine` (valid:
    within the batch's count) can reach the warp's rectangle `rect` (warp_pixel_rect). Lanes test one
    record each, so a warp culls 32 records with one test apiece. Every lane of the warp must call it;
    `mine` is read even where not valid (a stale shared-memory slot of the batch, never used)."""
    touches = int(0)
    if valid:
        touches = record_touches_rect(mine, rect[0], rect[1], rect[2], rect[3])
    return warp_ballot(touches)


def _check_batch(batch: int) -> None:
    """Culling reads a whole chunk of 32 records of the batch (chunk_mask), so the batch must hold whole chunks."""
    if batch <= 0 or batch % 32:
        raise ValueError(f"batch must be a positive multiple of 32 for the culled kernels, got {batch}")


def _launch_bounds(min_blocks_per_sm: int, block_threads: int = PIXELS_PER_TILE) -> dict:
    """wp.kernel's arguments for a __launch_bounds__ request that fits `min_blocks_per_sm` 256-thread
    blocks' worth of threads per SM in the register file, for blocks of `block_threads` (none for 0)."""
    if min_blocks_per_sm < 0:
        raise ValueError(f"min_blocks_per_sm must be >= 0, got {min_blocks_per_sm}")
    if block_threads <= 0 or PIXELS_PER_TILE % block_threads:
        raise ValueError(f"block_threads must divide {PIXELS_PER_TILE}, got {block_threads}")
    blocks = min_blocks_per_sm * (PIXELS_PER_TILE // block_threads)
    return dict(launch_bounds=(block_threads, blocks)) if min_blocks_per_sm else {}


@wp.func
def tile_walk_pixel(flat: int, compact_warps: int, tiles_x: int, tiles_per_camera: int) -> wp.vec4i:
    """(camera tile, camera, x, y) of thread `flat` (block * block width + lane) of a batched launch, a tile
    being PIXELS_PER_TILE consecutive threads: warps of 8 x 4 pixels with `compact_warps` (a small
    Gaussian reaches fewer of them; geometry.tile_pixel_compact), else 16 x 2 strips. Kernels pass it as
    a compile-time constant, so the compiler keeps only the branch taken."""
    camera_tile = flat / PIXELS_PER_TILE
    in_tile = flat - camera_tile * PIXELS_PER_TILE
    where = wp.vec3i()
    if compact_warps != 0:
        where = tile_pixel_compact(camera_tile, in_tile, tiles_x, tiles_per_camera)
    else:
        where = tile_pixel(camera_tile, in_tile, tiles_x, tiles_per_camera)
    return wp.vec4i(camera_tile, where[0], where[1], where[2])


@functools.cache
def composite_tiles_culled_kernel(num_channels: int, batch: int, min_blocks_per_sm: int = 0,
                                  block_threads: int = PIXELS_PER_TILE, compact_warps: bool = False) -> wp.Kernel:
    """Forward compositing over shared-memory batches in which each warp walks only the records that can
    reach its own pixels: per 32 records of a batch, each lane tests one against the rectangle of the
    warp's pixels (chunk_mask) and a ballot gives the warp the ones to walk. A tile's records are binned
    against the whole 16 x 16 tile, so most of them miss any one warp's pixels.

    The warp walks converged (a saturated pixel through flags, not an early exit), so a record's visibility
    is reduced over the warp (one integer max instruction) and added by one lane with one atomic, and the
    record's id comes from the record itself: no per-pixel loads of either. A warp stops when all its
    pixels are saturated, the block when all its warps are.

    Args:
        num_channels: composited channels (colours, then features).
        batch: records per shared-memory batch, a positive multiple of 32.
        min_blocks_per_sm: > 0 asks CUDA's compiler (__launch_bounds__) to fit that many 256-thread blocks'
            worth of threads per SM in the register file; 0 leaves the register count to the compiler.
        block_threads: the launch's block width: a 16 x 16 tile is PIXELS_PER_TILE / block_threads blocks,
            each loading the tile's records for its own rows.
        compact_warps: each warp an 8 x 4 block of the tile instead of a 16 x 2 strip (tile_walk_pixel).
    """
    _check_batch(batch)
    Channels = channel_vector(num_channels)
    compact = int(compact_warps)

    def composite_tiles_culled(
        ranges: wp.array2d(dtype=wp.int32),
        records: wp.array(dtype=SplatRecord),
        record_channels: wp.array(dtype=Channels),
        background: wp.array(dtype=Channels),
        width: int,
        height: int,
        tiles_x: int,
        tiles_per_camera: int,
        out_channels: wp.array(dtype=Channels),
        out_depth: wp.array(dtype=float),
        out_alpha: wp.array(dtype=float),
        out_final_transmittance: wp.array(dtype=float),
        out_last_index: wp.array(dtype=wp.int32),
        out_visibility: wp.array(dtype=float),
    ):
        block, lane = wp.tid()
        at = tile_walk_pixel(block * wp.block_dim() + lane, wp.static(compact), tiles_x, tiles_per_camera)
        px = at[2]
        py = at[3]
        inside = px < width and py < height
        fx = float(px)
        fy = float(py)
        start = ranges[at[0], 0]
        end = ranges[at[0], 1]
        transmittance = float(1.0)
        acc = Channels()
        depth = float(0.0)
        last = start - 1
        alive = int(0)
        if inside:
            alive = 1
        rect = warp_pixel_rect(px, py)
        chunk_width = warp_width()
        num_batches = (end - start + batch - 1) / batch
        for b in range(num_batches):
            base = start + b * batch
            recs = wp.tile_load(records, shape=batch, offset=base, storage="shared")
            chans = wp.tile_load(record_channels, shape=batch, offset=base, storage="shared")
            count = wp.min(batch, end - base)
            if warp_any(alive) != 0:
                for chunk_index in range((count + chunk_width - 1) / chunk_width):
                    chunk = chunk_index * chunk_width
                    mask = chunk_mask(wp.tile_extract(recs, chunk + warp_lane()), chunk + warp_lane() < count, rect)
                    while mask != 0:  # front to back over the chunk's records that can reach the warp
                        bit = lowest_set_bit(mask)
                        mask = clear_bit(mask, bit)
                        j = chunk + bit
                        r = wp.tile_extract(recs, j)
                        s = record_s(r, fx, fy)
                        step = wp.vec2(0.0, transmittance)
                        if alive != 0:
                            step = blend_step(r[5], s, transmittance)
                        weight = float(0.0)
                        if step[0] > 0.0:  # reaches this pixel
                            if is_saturated(step):
                                alive = 0  # this record and every later one are left out
                            else:
                                weight = step[0]
                                acc += weight * wp.tile_extract(chans, j)
                                depth += weight * r[6]
                                transmittance = step[1]
                                last = base + j
                        if warp_any(int(weight > 0.0)) != 0:
                            most = warp_max_nonnegative(weight)
                            if warp_lane() == 0:
                                atomic_max_nonnegative(out_visibility, float_bits_as_int(r[RECORD_ID]), most)
                        if warp_any(alive) == 0:
                            break
                    if warp_any(alive) == 0:
                        break
            # The whole block leaves together once every pixel is saturated (all must reach the vote).
            if block_any(alive) == 0:
                break
        if inside:
            pixel = (at[1] * height + py) * width + px
            out_channels[pixel] = acc + transmittance * background[0]
            out_depth[pixel] = depth
            out_alpha[pixel] = 1.0 - transmittance
            out_final_transmittance[pixel] = transmittance
            out_last_index[pixel] = last

    return wp.kernel(composite_tiles_culled, enable_backward=False, module="unique",
                     **_launch_bounds(min_blocks_per_sm, block_threads))


@functools.cache
def record_gradient_adder(num_channels: int, appearance: bool) -> wp.Function:
    """A native function adding one record's gradients, summed over the warp, to its gradient row
    (columns as splat_records.GRAD_*), through the transposed butterfly of warp_reduce.py: one atomic
    instruction per row. Without `appearance` only the geometric columns (mean, conic, depth) are summed
    and added."""
    Channels = channel_vector(num_channels)
    values = ["adj_mean[0]", "adj_mean[1]", "adj_conic[0]", "adj_conic[1]", "adj_conic[2]", "adj_depth"]
    assert len(values) == GRAD_GEOMETRY == GRAD_DEPTH + 1
    if appearance:
        values += ["adj_opacity"] + [f"adj_channels[{q}]" for q in range(num_channels)]
        assert len(values) == GRAD_CHANNELS + num_channels and values[GRAD_OPACITY] == "adj_opacity"

    def add_record_gradients(
        adj_mean: wp.vec2,
        adj_conic: wp.vec3,
        adj_opacity: float,
        adj_depth: float,
        adj_channels: Channels,
        out: wp.array2d(dtype=float),
        row: int,
    ): ...

    # One function per width: a distinct name keeps each native body apart.
    name = f"add_record_gradients_{num_channels}_{'all' if appearance else 'geometry'}"
    add_record_gradients.__name__ = add_record_gradients.__qualname__ = name
    return wp.func_native(transposed_sum_snippet(values, "out", "row"))(add_record_gradients)


@functools.cache
def composite_tiles_culled_backward_kernel(num_channels: int, batch: int, appearance: bool = True,
                                          min_blocks_per_sm: int = 0, block_threads: int = PIXELS_PER_TILE,
                                          compact_warps: bool = False) -> wp.Kernel:
    """Back-to-front backward over shared-memory batches, walking the tile's list from its end, each warp
    only the records that can reach its pixels (as composite_tiles_culled_kernel: exact, since a record
    no lane reaches changes no lane's state), with warp-summed gradient atomics: every lane walks every
    record the warp walks (skipping by flags, not branches), so the warp is converged where it sums and
    adds. A warp starts at its own last contributor, not the block's. Gradients go to rows
    [C*N, GRAD_CHANNELS + num_channels] (splat_records.py), found by the id each record carries.

    Args:
        num_channels, batch, min_blocks_per_sm, block_threads, compact_warps: as composite_tiles_culled_kernel
            (any forward may go with any backward: they meet only through per-pixel buffers).
        appearance: False where nothing needs opacity or channel gradients (tracking): only the rows'
            geometric columns are computed and added.
    """
    _check_batch(batch)
    Channels = channel_vector(num_channels)
    add_row = record_gradient_adder(num_channels, appearance)
    compact = int(compact_warps)

    def composite_tiles_culled_backward(
        ranges: wp.array2d(dtype=wp.int32),
        records: wp.array(dtype=SplatRecord),
        record_channels: wp.array(dtype=Channels),
        background: wp.array(dtype=Channels),
        final_transmittance: wp.array(dtype=float),
        last_index: wp.array(dtype=wp.int32),
        adj_out_channels: wp.array(dtype=Channels),
        adj_out_depth: wp.array(dtype=float),
        adj_out_alpha: wp.array(dtype=float),
        width: int,
        height: int,
        tiles_x: int,
        tiles_per_camera: int,
        adj_rows: wp.array2d(dtype=float),
    ):
        block, lane = wp.tid()
        at = tile_walk_pixel(block * wp.block_dim() + lane, wp.static(compact), tiles_x, tiles_per_camera)
        px = at[2]
        py = at[3]
        fx = float(px)
        fy = float(py)
        start = ranges[at[0], 0]
        end = ranges[at[0], 1]
        last = start - 1
        t_final = float(1.0)
        adj_c = Channels()
        adj_d = float(0.0)
        adj_a = float(0.0)
        if px < width and py < height:
            pixel = (at[1] * height + py) * width + px
            last = last_index[pixel]
            t_final = final_transmittance[pixel]
            adj_c = adj_out_channels[pixel]
            adj_d = adj_out_depth[pixel]
            adj_a = adj_out_alpha[pixel]
        adj_alpha_net = adj_a - wp.dot(background[0], adj_c)
        transmittance = t_final
        behind_c = Channels()
        behind_d = float(0.0)
        # Batches past every pixel's last contributor hold nothing to differentiate, nor do the records
        # of a batch past this warp's last contributor.
        block_last = wp.tile_extract(wp.tile_max(wp.tile(last)), 0)
        warp_last = warp_max_int(last)
        rect = warp_pixel_rect(px, py)
        chunk_width = warp_width()
        num_batches = (end - start + batch - 1) / batch
        for bb in range(num_batches):
            base = start + (num_batches - 1 - bb) * batch
            if base <= block_last:
                recs = wp.tile_load(records, shape=batch, offset=base, storage="shared")
                chans = wp.tile_load(record_channels, shape=batch, offset=base, storage="shared")
                count = wp.max(0, wp.min(wp.min(batch, end - base), warp_last - base + 1))
                num_chunks = (count + chunk_width - 1) / chunk_width
                for chunk_index in range(num_chunks):
                    chunk = (num_chunks - 1 - chunk_index) * chunk_width
                    mask = chunk_mask(wp.tile_extract(recs, chunk + warp_lane()), chunk + warp_lane() < count, rect)
                    while mask != 0:  # back to front over the chunk's records that can reach the warp
                        bit = highest_set_bit(mask)
                        mask = clear_bit(mask, bit)
                        j = chunk + bit
                        r = wp.tile_extract(recs, j)
                        dx = fx - r[0]
                        dy = fy - r[1]
                        conic = wp.vec3(r[2], r[3], r[4])
                        opacity = r[5]
                        # exp only where the record can reach this pixel: most of a tile's records don't.
                        reach = wp.vec2()
                        if base + j <= last:
                            reach = reached_alpha(opacity, quadratic_form(conic, dx, dy))
                        alpha = reach[0]
                        adj_ch = Channels()
                        adj_z = float(0.0)
                        adj_op = float(0.0)
                        adj_mean = wp.vec2()
                        adj_conic = wp.vec3()
                        if alpha > 0.0:
                            transmittance = unblend(alpha, transmittance)
                            weight = alpha * transmittance
                            color = wp.tile_extract(chans, j)
                            z = r[6]
                            if wp.static(appearance):
                                adj_ch = weight * adj_c
                            adj_z = weight * adj_d
                            adj_alpha = alpha_adjoint(alpha, transmittance, t_final, color, behind_c, adj_c, z,
                                                      behind_d, adj_d, adj_alpha_net)
                            behind_c = seen_through(alpha, color, behind_c)
                            behind_d = seen_through(alpha, z, behind_d)
                            adj_mean, adj_conic, adj_op = splat_adjoint(adj_alpha, alpha, reach[1], opacity, conic,
                                                                        dx, dy)
                        if warp_any(int(alpha > 0.0)) != 0:
                            add_row(adj_mean, adj_conic, adj_op, adj_z, adj_ch, adj_rows,
                                    float_bits_as_int(r[RECORD_ID]))

    return wp.kernel(composite_tiles_culled_backward, enable_backward=False, module="unique",
                     **_launch_bounds(min_blocks_per_sm, block_threads))


composite_tiles_warp_backward_kernel = composite_tiles_culled_backward_kernel
"""The name it had while the culled variant was called 'warp' (issue 36), kept for callers of it."""
