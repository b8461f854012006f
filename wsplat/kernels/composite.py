"""Front-to-back compositing of every output (channels, depth, silhouette) in one pass per pixel.

One thread per pixel, one 256-thread block per 16x16 tile; all threads of a block walk the same
depth-sorted list of the tile's Gaussians, so their loads are broadcasts within the block.
"""

import functools

import warp as wp

from .channels import channel_vector
from .constants import ALPHA_MIN, S_CUTOFF, T_MIN
from .geometry import gaussian_alpha, quadratic_form, tile_pixel
from .warp_reduce import atomic_max_nonnegative


@functools.cache
def composite_tiles_kernel(num_channels: int) -> wp.Kernel:
    """The forward compositing kernel for `num_channels` channels (compiled once per channel count)."""
    Channels = channel_vector(num_channels)

    def composite_tiles(
        ranges: wp.array2d(dtype=wp.int32),
        sorted_ids: wp.array(dtype=wp.int32),
        means2d: wp.array(dtype=wp.vec2),
        conics: wp.array(dtype=wp.vec3),
        depths: wp.array(dtype=float),
        opacities: wp.array(dtype=float),
        channels: wp.array(dtype=Channels),
        background: wp.array(dtype=Channels),
        num_gaussians: int,
        width: int,
        height: int,
        tiles_x: int,
        tiles_per_camera: int,
        tile_offset: int,
        tile_stride: int,
        out_channels: wp.array(dtype=Channels),
        out_depth: wp.array(dtype=float),
        out_alpha: wp.array(dtype=float),
        out_final_transmittance: wp.array(dtype=float),
        out_last_index: wp.array(dtype=wp.int32),
        out_visibility: wp.array(dtype=float),
    ):
        part_tile, lane = wp.tid()
        # This launch's share of the tiles: every tile_stride-th from tile_offset (CPU threads split a render).
        camera_tile = tile_offset + part_tile * tile_stride
        where = tile_pixel(camera_tile, lane, tiles_x, tiles_per_camera)
        c = where[0]
        px = where[1]
        py = where[2]
        if px >= width or py >= height:
            return
        pixel = (c * height + py) * width + px
        fx = float(px)
        fy = float(py)
        start = ranges[camera_tile, 0]
        end = ranges[camera_tile, 1]
        transmittance = float(1.0)
        acc = Channels()
        depth = float(0.0)
        last = start - 1
        for k in range(start, end):
            ci = sorted_ids[k]
            g = ci - c * num_gaussians
            mean = means2d[ci]
            s = quadratic_form(conics[ci], fx - mean[0], fy - mean[1])
            if s > S_CUTOFF:
                continue
            alpha = gaussian_alpha(opacities[g], s)
            if alpha < ALPHA_MIN:
                continue
            next_t = transmittance * (1.0 - alpha)
            if next_t < T_MIN:
                break
            weight = alpha * transmittance
            acc += weight * channels[g]
            depth += weight * depths[ci]
            # Reading first skips almost all atomics: a Gaussian's weight rarely beats its running max.
            if weight > out_visibility[ci]:
                atomic_max_nonnegative(out_visibility, ci, weight)
            transmittance = next_t
            last = k
        out_channels[pixel] = acc + transmittance * background[0]
        out_depth[pixel] = depth
        out_alpha[pixel] = 1.0 - transmittance
        out_final_transmittance[pixel] = transmittance
        out_last_index[pixel] = last

    return wp.kernel(composite_tiles, enable_backward=False, module="unique")
