"""The tracking loss (the paper's Eq. 10) and its gradient in one pass over the pixels.

Per pixel p with a measured depth and a silhouette above the threshold (the mask M):
    l_p = color_weight * sum_k |C_pk - C*_pk| + depth_weight * |D_p - D*_p|
with D_p the rendered depth, or with `normalise_depth` the rendered depth over max(alpha, ALPHA_FLOOR).
The kernel writes dl/dC, dl/dD (and dl/dalpha through the normalisation) per pixel and adds the block's
sum of l_p to one scalar: the backward is then a scale by the incoming gradient, no second pass.
|x|' is sign(x) with sign(0) = 0, as torch's abs.
"""

import warp as wp

from neds_slam.kernels.l1 import sign_or_zero

ALPHA_FLOOR = wp.constant(1.0e-6)
"""The silhouette is clamped to this before dividing the depth by it (normalise_depth)."""


@wp.kernel(enable_backward=False)
def tracking_loss_tiles(
    rendered_color: wp.array(dtype=wp.vec3),
    rendered_depth: wp.array(dtype=float),
    rendered_alpha: wp.array(dtype=float),
    color: wp.array(dtype=wp.vec3),
    depth: wp.array(dtype=float),
    num_pixels: int,
    silhouette_threshold: float,
    color_weight: float,
    depth_weight: float,
    normalise_depth: int,
    out_loss: wp.array(dtype=float),
    out_adj_color: wp.array(dtype=wp.vec3),
    out_adj_depth: wp.array(dtype=float),
    out_adj_alpha: wp.array(dtype=float),
):
    block, lane = wp.tid()
    p = block * wp.block_dim() + lane
    value = float(0.0)
    if p < num_pixels:
        adj_c = wp.vec3()
        adj_d = float(0.0)
        adj_a = float(0.0)
        measured = depth[p]
        alpha = rendered_alpha[p]
        if measured > 0.0 and alpha > silhouette_threshold:
            dc = rendered_color[p] - color[p]
            d = rendered_depth[p]
            scale = float(1.0)
            if normalise_depth != 0:
                scale = 1.0 / wp.max(alpha, ALPHA_FLOOR)
            dd = d * scale - measured
            value = color_weight * (wp.abs(dc[0]) + wp.abs(dc[1]) + wp.abs(dc[2])) + depth_weight * wp.abs(dd)
            adj_c = color_weight * wp.vec3(sign_or_zero(dc[0]), sign_or_zero(dc[1]), sign_or_zero(dc[2]))
            adj_d = depth_weight * sign_or_zero(dd) * scale
            if normalise_depth != 0 and alpha >= ALPHA_FLOOR:
                adj_a = -adj_d * d * scale  # d(d / alpha)/d alpha = -d / alpha^2
        out_adj_color[p] = adj_c
        out_adj_depth[p] = adj_d
        out_adj_alpha[p] = adj_a
    total = wp.tile_sum(wp.tile(value))
    if lane == 0:
        wp.atomic_add(out_loss, 0, wp.tile_extract(total, 0))
