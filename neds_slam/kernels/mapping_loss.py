"""The mapping loss lambda_c [lambda L1(C) + (1 - lambda)(1 - SSIM(C))] + lambda_d L1(D) in a few passes.

SSIM is the evaluation's (neds_slam.evaluation.image.ssim): an 11-tap separable Gaussian window in valid
mode over the five local statistics mu_x, mu_y, E[x^2], E[y^2], E[xy] of each colour channel. The blurs
stay torch convolutions; these kernels do everything elementwise around them:

- `stack_ssim_inputs` writes the fifteen [H, W] planes to blur (x, y, x^2, y^2, xy per channel, NCHW),
- `mapping_loss_terms` adds up the SSIM map and the two L1 terms (block sums, one atomic each) and writes
  dS/dmu_x, dS/dE[x^2], dS/dE[xy] per output pixel and channel (y is the fixed target: no gradient),
- `mapping_loss_total` turns the four sums into the loss (one thread, so no host read),
- `mapping_loss_backward` combines the blurred-back partials with the L1 signs into dL/dC and dL/dD,
  scaled by the incoming gradient read on the device.

Plane order of the statistics: plane k * 3 + c is statistic k (x, y, xx, yy, xy) of channel c. The
partials use plane k * 3 + c for k = 0 (mu_x), 1 (E[x^2]), 2 (E[xy]).
"""

import warp as wp

from neds_slam.kernels.l1 import sign_or_zero

SUM_SSIM = wp.constant(0)
SUM_COLOR_L1 = wp.constant(1)
SUM_DEPTH_L1 = wp.constant(2)
SUM_DEPTH_COUNT = wp.constant(3)
NUM_SUMS = 4

NUM_STAT_PLANES = 5 * 3
"""Planes of `stack_ssim_inputs`' output: five statistics (x, y, x^2, y^2, xy) per colour channel."""
NUM_PARTIAL_PLANES = 3 * 3
"""Planes of `mapping_loss_terms`' partials: dS/dmu_x, dS/dE[x^2], dS/dE[xy] per colour channel."""


@wp.kernel(enable_backward=False)
def stack_ssim_inputs(
    rendered_color: wp.array2d(dtype=wp.vec3),
    color: wp.array2d(dtype=wp.vec3),
    out_planes: wp.array3d(dtype=float),
):
    y, x = wp.tid()
    a = rendered_color[y, x]
    b = color[y, x]
    for c in range(3):
        out_planes[c, y, x] = a[c]
        out_planes[3 + c, y, x] = b[c]
        out_planes[6 + c, y, x] = a[c] * a[c]
        out_planes[9 + c, y, x] = b[c] * b[c]
        out_planes[12 + c, y, x] = a[c] * b[c]


@wp.kernel(enable_backward=False)
def mapping_loss_terms(
    rendered_color: wp.array(dtype=wp.vec3),
    rendered_depth: wp.array(dtype=float),
    color: wp.array(dtype=wp.vec3),
    depth: wp.array(dtype=float),
    stats: wp.array3d(dtype=float),
    width: int,
    height: int,
    c1: float,
    c2: float,
    out_sums: wp.array(dtype=float),
    out_partials: wp.array3d(dtype=float),
):
    block, lane = wp.tid()
    p = block * wp.block_dim() + lane
    ssim_value = float(0.0)
    color_l1 = float(0.0)
    depth_l1 = float(0.0)
    depth_count = float(0.0)
    if p < width * height:
        dc = rendered_color[p] - color[p]
        color_l1 = wp.abs(dc[0]) + wp.abs(dc[1]) + wp.abs(dc[2])
        measured = depth[p]
        if measured > 0.0:
            depth_l1 = wp.abs(rendered_depth[p] - measured)
            depth_count = 1.0
        y = p / width
        x = p - y * width
        if y < stats.shape[1] and x < stats.shape[2]:
            for c in range(3):
                mu_x = stats[c, y, x]
                mu_y = stats[3 + c, y, x]
                var_x = stats[6 + c, y, x] - mu_x * mu_x
                var_y = stats[9 + c, y, x] - mu_y * mu_y
                cov = stats[12 + c, y, x] - mu_x * mu_y
                a1 = 2.0 * mu_x * mu_y + c1
                a2 = 2.0 * cov + c2
                b1 = mu_x * mu_x + mu_y * mu_y + c1
                b2 = var_x + var_y + c2
                inv = 1.0 / (b1 * b2)
                s = a1 * a2 * inv
                ssim_value += s
                # d s / d(mu_x, E[x^2], E[xy]) through a1, a2, b1, b2 (var_x and cov depend on mu_x too).
                d_mu = (2.0 * mu_y * a2 - 2.0 * mu_y * a1) * inv - s * (2.0 * mu_x * b2 - 2.0 * mu_x * b1) * inv
                out_partials[c, y, x] = d_mu
                out_partials[3 + c, y, x] = -s / b2
                out_partials[6 + c, y, x] = 2.0 * a1 * inv
    t = wp.tile_sum(wp.tile(wp.vec4(ssim_value, color_l1, depth_l1, depth_count), preserve_type=True))
    if lane == 0:
        total = wp.tile_extract(t, 0)
        wp.atomic_add(out_sums, SUM_SSIM, total[0])
        wp.atomic_add(out_sums, SUM_COLOR_L1, total[1])
        wp.atomic_add(out_sums, SUM_DEPTH_L1, total[2])
        wp.atomic_add(out_sums, SUM_DEPTH_COUNT, total[3])


@wp.kernel(enable_backward=False)
def mapping_loss_total(
    sums: wp.array(dtype=float),
    num_values: float,
    num_ssim_values: float,
    color_weight: float,
    depth_weight: float,
    l1_weight: float,
    out_loss: wp.array(dtype=float),
):
    color_term = l1_weight * sums[SUM_COLOR_L1] / num_values
    if l1_weight < 1.0:
        color_term += (1.0 - l1_weight) * (1.0 - sums[SUM_SSIM] / num_ssim_values)
    out_loss[0] = color_weight * color_term + depth_weight * sums[SUM_DEPTH_L1] / wp.max(sums[SUM_DEPTH_COUNT], 1.0)


@wp.kernel(enable_backward=False)
def mapping_loss_backward(
    grad_loss: wp.array(dtype=float),
    sums: wp.array(dtype=float),
    rendered_color: wp.array2d(dtype=wp.vec3),
    rendered_depth: wp.array2d(dtype=float),
    color: wp.array2d(dtype=wp.vec3),
    depth: wp.array2d(dtype=float),
    blurred_partials: wp.array3d(dtype=float),
    num_values: float,
    num_ssim_values: float,
    color_weight: float,
    depth_weight: float,
    l1_weight: float,
    out_adj_color: wp.array2d(dtype=wp.vec3),
    out_adj_depth: wp.array2d(dtype=float),
):
    y, x = wp.tid()
    g = grad_loss[0]
    a = rendered_color[y, x]
    b = color[y, x]
    l1_scale = g * color_weight * l1_weight / num_values
    ssim_scale = -g * color_weight * (1.0 - l1_weight) / num_ssim_values
    adj = wp.vec3()
    for c in range(3):
        d_ssim = blurred_partials[c, y, x] + 2.0 * a[c] * blurred_partials[3 + c, y, x] + b[c] * blurred_partials[6 + c, y, x]
        adj[c] = l1_scale * sign_or_zero(a[c] - b[c]) + ssim_scale * d_ssim
    out_adj_color[y, x] = adj
    adj_d = float(0.0)
    measured = depth[y, x]
    if measured > 0.0:
        adj_d = g * depth_weight * sign_or_zero(rendered_depth[y, x] - measured) / wp.max(sums[SUM_DEPTH_COUNT], 1.0)
    out_adj_depth[y, x] = adj_d
