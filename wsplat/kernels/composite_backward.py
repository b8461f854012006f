"""Hand-written back-to-front backward of the compositing pass.

Warp cannot differentiate the forward's dynamic loop with its running product, so this kernel walks
each pixel's list from its last contributor back to the first, with blend.py's adjoint step: the
transmittance recovered by division, what lies behind each Gaussian as a running blend.
"""

import functools

import warp as wp

from .blend import alpha_adjoint, reached_alpha, seen_through, splat_adjoint, unblend
from .channels import channel_vector
from .geometry import part_tile_pixel, quadratic_form
from .splat_records import add_gradient_row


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
        at = part_tile_pixel(part_tile, lane, tile_offset, tile_stride, tiles_x, tiles_per_camera)
        c = at[1]
        if at[2] >= width or at[3] >= height:
            return
        pixel = (c * height + at[3]) * width + at[2]
        fx = float(at[2])
        fy = float(at[3])
        start = ranges[at[0], 0]
        last = last_index[pixel]
        t_final = final_transmittance[pixel]
        transmittance = t_final
        adj_c = adj_out_channels[pixel]
        adj_d = adj_out_depth[pixel]
        adj_alpha_net = adj_out_alpha[pixel] - wp.dot(background[0], adj_c)
        behind_c = Channels()
        behind_d = float(0.0)
        for step in range(last - start + 1):
            k = last - step
            ci = sorted_ids[k]
            g = ci - c * num_gaussians
            mean = means2d[ci]
            conic = conics[ci]
            dx = fx - mean[0]
            dy = fy - mean[1]
            opacity = opacities[g]
            reach = reached_alpha(opacity, quadratic_form(conic, dx, dy))
            alpha = reach[0]
            if alpha == 0.0:
                continue  # does not reach this pixel
            transmittance = unblend(alpha, transmittance)
            weight = alpha * transmittance
            color = channels[g]
            z = depths[ci]
            adj_alpha = alpha_adjoint(alpha, transmittance, t_final, color, behind_c, adj_c, z, behind_d, adj_d,
                                      adj_alpha_net)
            behind_c = seen_through(alpha, color, behind_c)
            behind_d = seen_through(alpha, z, behind_d)
            adj_mean, adj_conic, adj_opacity = splat_adjoint(adj_alpha, alpha, reach[1], opacity, conic, dx, dy)
            add_gradient_row(adj_rows, ci, adj_mean, adj_conic, adj_opacity, weight * adj_d, weight * adj_c)

    return wp.kernel(composite_tiles_backward, enable_backward=False, module="unique")
