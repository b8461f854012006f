"""Hand-written back-to-front backward of the compositing pass.

Warp cannot differentiate the forward's dynamic loop with its running product, so this kernel walks
each pixel's list from its last contributor back to the first, recovering the transmittance by
division (alpha <= 0.99 keeps that stable) and the colour behind each Gaussian as a running sum.
"""

import functools

import warp as wp

from .channels import channel_vector
from .constants import ALPHA_MAX, ALPHA_MIN, S_CUTOFF
from .geometry import gaussian_alpha, quadratic_form, tile_pixel
from .splat_records import GRAD_CHANNELS, GRAD_CONIC, GRAD_DEPTH, GRAD_MEAN, GRAD_OPACITY
from .warp_reduce import fast_exp


@functools.cache
def composite_tiles_backward_kernel(num_channels: int) -> wp.Kernel:
    """The compositing backward kernel for `num_channels` channels, adding into gradient rows
    [C*N, GRAD_CHANNELS + num_channels] (splat_records.py) indexed by (camera, Gaussian)."""
    Channels = channel_vector(num_channels)

    def composite_tiles_backward(
        ranges: wp.array2d(dtype=wp.int32),
        sorted_ids: wp.array(dtype=wp.int32),
        means2d: wp.array(dtype=wp.vec2),
        conics: wp.array(dtype=wp.vec3),
        depths: wp.array(dtype=float),
        opacities: wp.array(dtype=float),
        channels: wp.array(dtype=Channels),
        background: wp.array(dtype=Channels),
        final_transmittance: wp.array(dtype=float),
        last_index: wp.array(dtype=wp.int32),
        adj_out_channels: wp.array(dtype=Channels),
        adj_out_depth: wp.array(dtype=float),
        adj_out_alpha: wp.array(dtype=float),
        num_gaussians: int,
        width: int,
        height: int,
        tiles_x: int,
        tiles_per_camera: int,
        tile_offset: int,
        tile_stride: int,
        adj_rows: wp.array2d(dtype=float),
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
        t_final = final_transmittance[pixel]
        transmittance = t_final
        adj_c = adj_out_channels[pixel]
        adj_d = adj_out_depth[pixel]
        adj_a = adj_out_alpha[pixel]
        adj_background = wp.dot(background[0], adj_c)
        behind_c = Channels()
        behind_d = float(0.0)
        prev_alpha = float(0.0)
        prev_c = Channels()
        prev_d = float(0.0)
        for step in range(last_index[pixel] - start + 1):
            k = last_index[pixel] - step
            ci = sorted_ids[k]
            g = ci - c * num_gaussians
            mean = means2d[ci]
            conic = conics[ci]
            dx = fx - mean[0]
            dy = fy - mean[1]
            s = quadratic_form(conic, dx, dy)
            if s > S_CUTOFF:
                continue
            opacity = opacities[g]
            alpha = gaussian_alpha(opacity, s)
            if alpha < ALPHA_MIN:
                continue
            one_minus = 1.0 - alpha
            transmittance = transmittance / one_minus
            weight = alpha * transmittance
            color = channels[g]
            z = depths[ci]
            for q in range(num_channels):
                wp.atomic_add(adj_rows, ci, GRAD_CHANNELS + q, weight * adj_c[q])
            wp.atomic_add(adj_rows, ci, GRAD_DEPTH, weight * adj_d)
            # What lies behind Gaussian k, as seen through it (background excluded; handled below).
            behind_c = prev_alpha * prev_c + (1.0 - prev_alpha) * behind_c
            behind_d = prev_alpha * prev_d + (1.0 - prev_alpha) * behind_d
            prev_alpha = alpha
            prev_c = color
            prev_d = z
            adj_alpha = transmittance * (wp.dot(color - behind_c, adj_c) + (z - behind_d) * adj_d)
            adj_alpha += (t_final / one_minus) * (adj_a - adj_background)
            e = fast_exp(-s)
            if opacity * e < ALPHA_MAX:
                wp.atomic_add(adj_rows, ci, GRAD_OPACITY, adj_alpha * e)
                adj_s = -adj_alpha * alpha
                wp.atomic_add(adj_rows, ci, GRAD_MEAN, -adj_s * (conic[0] * dx + conic[1] * dy))
                wp.atomic_add(adj_rows, ci, GRAD_MEAN + 1, -adj_s * (conic[1] * dx + conic[2] * dy))
                wp.atomic_add(adj_rows, ci, GRAD_CONIC, 0.5 * adj_s * dx * dx)
                wp.atomic_add(adj_rows, ci, GRAD_CONIC + 1, adj_s * dx * dy)
                wp.atomic_add(adj_rows, ci, GRAD_CONIC + 2, 0.5 * adj_s * dy * dy)

    return wp.kernel(composite_tiles_backward, enable_backward=False, module="unique")
