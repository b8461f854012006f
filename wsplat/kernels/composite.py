"""Front-to-back compositing of every output (channels, depth, silhouette) in one pass per pixel.

One thread per pixel, one 256-thread block per 16x16 tile; all threads of a block walk the same
depth-sorted list of the tile's Gaussians, so their loads are broadcasts within the block. The step at
each Gaussian is blend.py's.
"""

import functools

import warp as wp

from .blend import blend_step, is_saturated
from .channels import channel_vector
from .geometry import part_tile_pixel, quadratic_form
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
        at = part_tile_pixel(part_tile, lane, tile_offset, tile_stride, tiles_x, tiles_per_camera)
        c = at[1]
        if at[2] >= width or at[3] >= height:
            return
        fx = float(at[2])
        fy = float(at[3])
        start = ranges[at[0], 0]
        transmittance = float(1.0)
        acc = Channels()
        depth = float(0.0)
        last = start - 1
        for k in range(start, ranges[at[0], 1]):
            ci = sorted_ids[k]
            g = ci - c * num_gaussians
            mean = means2d[ci]
            step = blend_step(opacities[g], quadratic_form(conics[ci], fx - mean[0], fy - mean[1]), transmittance)
            weight = step[0]
            if weight == 0.0:
                continue  # does not reach this pixel
            if is_saturated(step):
                break
            acc += weight * channels[g]
            depth += weight * depths[ci]
            # Reading first skips almost all atomics: a Gaussian's weight rarely beats its running max.
            if weight > out_visibility[ci]:
                atomic_max_nonnegative(out_visibility, ci, weight)
            transmittance = step[1]
            last = k
        pixel = (c * height + at[3]) * width + at[2]
        out_channels[pixel] = acc + transmittance * background[0]
        out_depth[pixel] = depth
        out_alpha[pixel] = 1.0 - transmittance
        out_final_transmittance[pixel] = transmittance
        out_last_index[pixel] = last

    return wp.kernel(composite_tiles, enable_backward=False, module="unique")
