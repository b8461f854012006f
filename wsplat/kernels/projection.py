"""Projection of 3D Gaussians to screen-space ellipses, and its hand-written backward.

Per (camera c, Gaussian g), flattened as ci = c * N + g, the forward writes the pixel-space mean, the
conic (inverse 2D covariance), the camera-frame depth, the screen extent and the number of tiles the
ellipse touches. The backward recomputes the forward's intermediates instead of storing them.
"""

import functools

import warp as wp

from .constants import BLUR_PX2, TILE_SIZE
from .record import SplatRecord
from .warp_reduce import int_bits_as_float
from .geometry import (
    binning_cutoff,
    fov_limits,
    gaussian_shape,
    is_finite3,
    projection_jacobian,
    rect_minimum,
    rotation_from_wxyz,
    rotation_part,
    screen_extent,
    translation_part,
    world_covariance,
)


@wp.func
def gaussian_is_finite(
    g: int,
    isotropic: int,
    means: wp.array(dtype=wp.vec3),
    radii: wp.array(dtype=float),
    scales: wp.array(dtype=wp.vec3),
    quats: wp.array(dtype=wp.vec4),
    opacities: wp.array(dtype=float),
    channels: wp.array2d(dtype=float),
) -> bool:
    """True if every parameter of Gaussian g is finite (a NaN anywhere must not poison the image) and in
    its range: opacity in [0, 1], radius or scales >= 0 (a negative one would otherwise render as its
    absolute value, since only its square enters the covariance)."""
    o = opacities[g]
    ok = is_finite3(means[g]) and wp.isfinite(o) and o >= 0.0 and o <= 1.0
    if isotropic != 0:
        ok = ok and wp.isfinite(radii[g]) and radii[g] >= 0.0
    else:
        q = quats[g]
        s = scales[g]
        ok = ok and is_finite3(s) and wp.min(wp.min(s[0], s[1]), s[2]) >= 0.0
        ok = ok and wp.isfinite(q[0] + q[1] + q[2] + q[3]) and wp.length(q) > 0.0
    for k in range(channels.shape[1]):
        ok = ok and wp.isfinite(channels[g, k])
    return ok


@wp.func
def tile_box(mean2d: wp.vec2, extent: wp.vec2, width: int, height: int) -> wp.vec4i:
    """Tile box (x0, y0, x1, y1) inclusive around the ellipse, clipped to the image; x1 < x0 if none."""
    lo_x = wp.max(mean2d[0] - extent[0], 0.0)
    hi_x = wp.min(mean2d[0] + extent[0], float(width - 1))
    lo_y = wp.max(mean2d[1] - extent[1], 0.0)
    hi_y = wp.min(mean2d[1] + extent[1], float(height - 1))
    if lo_x > hi_x or lo_y > hi_y:
        return wp.vec4i(0, 0, -1, -1)
    return wp.vec4i(
        int(wp.floor(lo_x)) / TILE_SIZE,
        int(wp.floor(lo_y)) / TILE_SIZE,
        int(wp.floor(hi_x)) / TILE_SIZE,
        int(wp.floor(hi_y)) / TILE_SIZE,
    )


@wp.func
def tile_is_touched(
    mean2d: wp.vec2, conic: wp.vec3, cutoff: float, tx: int, ty: int, width: int, height: int
) -> bool:
    """True if the ellipse s <= cutoff reaches some point of the tile's pixel-centre rectangle."""
    x0 = float(tx * TILE_SIZE)
    y0 = float(ty * TILE_SIZE)
    x1 = float(wp.min(tx * TILE_SIZE + TILE_SIZE - 1, width - 1))
    y1 = float(wp.min(ty * TILE_SIZE + TILE_SIZE - 1, height - 1))
    return rect_minimum(conic, mean2d, x0, x1, y0, y1) <= cutoff


@wp.kernel(enable_backward=False)
def project_gaussians(
    means: wp.array(dtype=wp.vec3),
    radii: wp.array(dtype=float),
    scales: wp.array(dtype=wp.vec3),
    quats: wp.array(dtype=wp.vec4),
    opacities: wp.array(dtype=float),
    channels: wp.array2d(dtype=float),
    camera_from_world: wp.array(dtype=wp.mat44),
    intrinsics: wp.array(dtype=wp.vec4),
    num_gaussians: int,
    isotropic: int,
    width: int,
    height: int,
    near: float,
    far: float,
    out_means2d: wp.array(dtype=wp.vec2),
    out_conics: wp.array(dtype=wp.vec3),
    out_depths: wp.array(dtype=float),
    out_radii_px: wp.array(dtype=wp.int32),
    out_tile_counts: wp.array(dtype=wp.int32),
    out_sort_depths: wp.array(dtype=float),
    out_sort_ids: wp.array(dtype=wp.int32),
    out_records: wp.array(dtype=SplatRecord),
):
    """Project Gaussian g into camera c; culled ones get zero tiles, zero radius and a sort depth of +inf.
    out_sort_ids gets ci itself: the values the depth sort carries along. out_records gets the
    compositing record of every Gaussian that touches a tile (left unwritten for the others, which no
    intersection refers to), so the gather copies one 32-byte record instead of reading five arrays."""
    c, g = wp.tid()
    ci = c * num_gaussians + g
    out_sort_ids[ci] = ci
    out_tile_counts[ci] = 0
    out_radii_px[ci] = 0
    out_sort_depths[ci] = wp.inf
    out_means2d[ci] = wp.vec2(0.0, 0.0)
    out_conics[ci] = wp.vec3(0.0, 0.0, 0.0)
    out_depths[ci] = 0.0
    if not gaussian_is_finite(g, isotropic, means, radii, scales, quats, opacities, channels):
        return
    opacity = opacities[g]
    cutoff = binning_cutoff(opacity)
    if not (cutoff > 0.0):
        return  # opacity below ALPHA_MIN: reaches no pixel anywhere
    view = camera_from_world[c]
    rot = rotation_part(view)
    p = rot * means[g] + translation_part(view)
    if not (p[2] > near and p[2] < far):
        return
    radius, scale, quat = gaussian_shape(isotropic, radii, scales, quats, g)
    cov_camera = rot * world_covariance(isotropic, radius, scale, quat) * wp.transpose(rot)
    intr = intrinsics[c]
    jac = projection_jacobian(p, intr, fov_limits(width, height, intr))
    cov2d = jac * cov_camera * wp.transpose(jac)
    a = cov2d[0, 0] + BLUR_PX2
    b = cov2d[0, 1]
    d = cov2d[1, 1] + BLUR_PX2
    det = a * d - b * b
    if not (det > 0.0):
        return
    conic = wp.vec3(d / det, -b / det, a / det)
    mean2d = wp.vec2(intr[0] * p[0] / p[2] + intr[2], intr[1] * p[1] / p[2] + intr[3])
    if not (wp.isfinite(mean2d[0]) and wp.isfinite(mean2d[1]) and wp.isfinite(conic[0] + conic[1] + conic[2])):
        return
    extent = screen_extent(conic, cutoff)
    box = tile_box(mean2d, extent, width, height)
    count = int(0)
    for ty in range(box[1], box[3] + 1):
        for tx in range(box[0], box[2] + 1):
            if tile_is_touched(mean2d, conic, cutoff, tx, ty, width, height):
                count += 1
    if count == 0:
        return
    out_tile_counts[ci] = count
    # Clamped: a diverged scale must not overflow the int (undefined in C; CPU and CUDA differ).
    out_radii_px[ci] = int(wp.ceil(wp.min(wp.max(extent[0], extent[1]), 1.0e7)))
    out_sort_depths[ci] = p[2]
    out_means2d[ci] = mean2d
    out_conics[ci] = conic
    out_depths[ci] = p[2]
    out_records[ci] = SplatRecord(mean2d[0], mean2d[1], conic[0], conic[1], conic[2], opacity, p[2],
                                  int_bits_as_float(ci))


@wp.func
def symmetric_gradient_conic(adj: wp.vec3) -> wp.mat33:
    """Symmetric 3x3 (zero last row/column) gradient of the conic [[a, b], [b, c]] from d/d(a, b, c)."""
    return wp.mat33(adj[0], 0.5 * adj[1], 0.0, 0.5 * adj[1], adj[2], 0.0, 0.0, 0.0, 0.0)


@wp.func
def clamped_column_gradient(coord: float, focal: float, iz: float, lo: float, hi: float, adj_j: float) -> wp.vec2:
    """(d/d coord, d/d z) through one Jacobian entry j = -focal clamp(coord / z, lo, hi) / z (j02 with x
    and fx, j12 with y and fy), given its adjoint adj_j. Inside the limits j = -focal coord / z^2; a
    clamped axis carries no gradient to coord."""
    iz2 = iz * iz
    u = coord * iz
    if u >= lo and u <= hi:
        return wp.vec2(-focal * iz2 * adj_j, 2.0 * focal * coord * iz2 * iz * adj_j)
    return wp.vec2(0.0, focal * wp.clamp(u, lo, hi) * iz2 * adj_j)


@wp.func
def jacobian_point_gradient(p: wp.vec3, intr: wp.vec4, lim: wp.vec4, adj_jac: wp.mat33) -> wp.vec3:
    """Gradient w.r.t. the camera-frame point through the EWA Jacobian (clamped axes carry none in x/y)."""
    fx = intr[0]
    fy = intr[1]
    iz = 1.0 / p[2]
    iz2 = iz * iz
    gx = clamped_column_gradient(p[0], fx, iz, lim[0], lim[1], adj_jac[0, 2])
    gy = clamped_column_gradient(p[1], fy, iz, lim[2], lim[3], adj_jac[1, 2])
    # j00 = fx / z and j11 = fy / z depend on z alone.
    return wp.vec3(gx[0], gy[0], -fx * iz2 * adj_jac[0, 0] - fy * iz2 * adj_jac[1, 1] + gx[1] + gy[1])


@wp.func
def quat_gradient(quat: wp.vec4, adj_rot: wp.mat33) -> wp.vec4:
    """Gradient w.r.t. the raw (unnormalised) wxyz quaternion from the gradient of its rotation matrix."""
    n = wp.length(quat)
    q = quat / n
    w = q[0]
    x = q[1]
    y = q[2]
    z = q[3]
    G = adj_rot
    dw = 2.0 * (-z * G[0, 1] + y * G[0, 2] + z * G[1, 0] - x * G[1, 2] - y * G[2, 0] + x * G[2, 1])
    dx = 2.0 * (y * G[0, 1] + z * G[0, 2] + y * G[1, 0] - 2.0 * x * G[1, 1] - w * G[1, 2] + z * G[2, 0] + w * G[2, 1] - 2.0 * x * G[2, 2])
    dy = 2.0 * (-2.0 * y * G[0, 0] + x * G[0, 1] + w * G[0, 2] + x * G[1, 0] + z * G[1, 2] - w * G[2, 0] + z * G[2, 1] - 2.0 * y * G[2, 2])
    dz = 2.0 * (-2.0 * z * G[0, 0] - w * G[0, 1] + x * G[0, 2] + w * G[1, 0] - 2.0 * z * G[1, 1] + y * G[1, 2] + x * G[2, 0] + y * G[2, 1])
    dq = wp.vec4(dw, dx, dy, dz)
    return (dq - q * wp.dot(q, dq)) / n


@functools.cache
def project_gaussians_backward_kernel(camera_gradient: bool = True, gaussian_gradient: bool = True) -> wp.Kernel:
    """The projection backward; each flag, when False, compiles its gradient out (static, not a branch).

    Without `camera_gradient` (mapping, a renderer user's scene fit: the camera has no requires_grad) the
    block-wide camera reduction goes: ncu put 41.5 % of this kernel's stall samples at its barrier at 3M
    Gaussians on an H100. Without `gaussian_gradient` (tracking: only the pose is optimised) the
    per-Gaussian gradient atomics go. The launch is the same either way (tiled, one camera per grid row).
    """

    def project_gaussians_backward(
        means: wp.array(dtype=wp.vec3),
        radii: wp.array(dtype=float),
        scales: wp.array(dtype=wp.vec3),
        quats: wp.array(dtype=wp.vec4),
        camera_from_world: wp.array(dtype=wp.mat44),
        intrinsics: wp.array(dtype=wp.vec4),
        tile_counts: wp.array(dtype=wp.int32),
        conics: wp.array(dtype=wp.vec3),
        adj_means2d: wp.array(dtype=wp.vec2),
        adj_conics: wp.array(dtype=wp.vec3),
        adj_depths: wp.array(dtype=float),
        num_gaussians: int,
        isotropic: int,
        width: int,
        height: int,
        adj_means: wp.array(dtype=wp.vec3),
        adj_radii: wp.array(dtype=float),
        adj_scales: wp.array(dtype=wp.vec3),
        adj_quats: wp.array(dtype=wp.vec4),
        adj_camera_from_world: wp.array(dtype=wp.mat44),
    ):
        """Chain the screen-space gradients back to the Gaussian parameters and to camera_from_world.

        Launched tiled (one camera per grid row, block_dim threads per block): each block sums its
        Gaussians' contributions to the camera gradient in shared memory and adds it once, instead of N
        atomics on the same 16 floats.
        """
        c, block, lane = wp.tid()
        g = block * wp.block_dim() + lane
        adj_view = wp.mat44()
        if g < num_gaussians:
            ci = c * num_gaussians + g
            if tile_counts[ci] > 0:  # reached some tile; an internal buffer, not the user's radii_px
                view = camera_from_world[c]
                rot = rotation_part(view)
                mean = means[g]
                p = rot * mean + translation_part(view)
                radius, scale, quat = gaussian_shape(isotropic, radii, scales, quats, g)
                cov_world = world_covariance(isotropic, radius, scale, quat)
                cov_camera = rot * cov_world * wp.transpose(rot)
                intr = intrinsics[c]
                lim = fov_limits(width, height, intr)
                jac = projection_jacobian(p, intr, lim)
                # conic = inverse(cov2d): d cov2d = -Q dQ Q
                conic = conics[ci]
                q3 = wp.mat33(conic[0], conic[1], 0.0, conic[1], conic[2], 0.0, 0.0, 0.0, 0.0)
                adj_cov2d = -(q3 * symmetric_gradient_conic(adj_conics[ci]) * q3)
                # cov2d = J cov_camera J^T
                adj_cov_camera = wp.transpose(jac) * adj_cov2d * jac
                adj_jac = 2.0 * adj_cov2d * jac * cov_camera
                # p: through the Jacobian, the pixel mean and the depth
                adj_p = jacobian_point_gradient(p, intr, lim, adj_jac)
                am = adj_means2d[ci]
                iz = 1.0 / p[2]
                adj_p += wp.vec3(intr[0] * iz * am[0], intr[1] * iz * am[1],
                                 -(intr[0] * p[0] * am[0] + intr[1] * p[1] * am[1]) * iz * iz)
                adj_p[2] += adj_depths[ci]
                # cov_camera = R cov_world R^T, p = R mean + t
                if wp.static(gaussian_gradient):
                    adj_cov_world = wp.transpose(rot) * adj_cov_camera * rot
                    wp.atomic_add(adj_means, g, wp.transpose(rot) * adj_p)
                    if isotropic != 0:
                        wp.atomic_add(adj_radii, g, 2.0 * radius * wp.trace(adj_cov_world))
                    else:
                        rq = rotation_from_wxyz(quat)
                        m = rq * wp.diag(scale)
                        adj_m = 2.0 * adj_cov_world * m
                        adj_scale = wp.vec3(
                            adj_m[0, 0] * rq[0, 0] + adj_m[1, 0] * rq[1, 0] + adj_m[2, 0] * rq[2, 0],
                            adj_m[0, 1] * rq[0, 1] + adj_m[1, 1] * rq[1, 1] + adj_m[2, 1] * rq[2, 1],
                            adj_m[0, 2] * rq[0, 2] + adj_m[1, 2] * rq[1, 2] + adj_m[2, 2] * rq[2, 2],
                        )
                        wp.atomic_add(adj_scales, g, adj_scale)
                        wp.atomic_add(adj_quats, g, quat_gradient(quat, adj_m * wp.diag(scale)))
                if wp.static(camera_gradient):
                    adj_rot = 2.0 * adj_cov_camera * rot * cov_world + wp.outer(adj_p, mean)
                    adj_view = wp.mat44(
                        adj_rot[0, 0], adj_rot[0, 1], adj_rot[0, 2], adj_p[0],
                        adj_rot[1, 0], adj_rot[1, 1], adj_rot[1, 2], adj_p[1],
                        adj_rot[2, 0], adj_rot[2, 1], adj_rot[2, 2], adj_p[2],
                        0.0, 0.0, 0.0, 0.0,
                    )
        if wp.static(camera_gradient):
            block_sum = wp.tile_sum(wp.tile(adj_view, preserve_type=True))
            wp.tile_atomic_add(adj_camera_from_world, block_sum, offset=c)

    return wp.kernel(project_gaussians_backward, enable_backward=False, module="unique")
