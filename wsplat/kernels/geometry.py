"""Shared @wp.func helpers: rotations, EWA projection pieces and ellipse/tile tests."""

import warp as wp

from .constants import ALPHA_MIN, BINNING_SLACK, FOV_MARGIN, S_CUTOFF, TILE_SIZE


@wp.func
def rotation_from_wxyz(q: wp.vec4) -> wp.mat33:
    """Rotation matrix of the quaternion q = (w, x, y, z), normalised here (q need not be unit)."""
    n = wp.length(q)
    w = q[0] / n
    x = q[1] / n
    y = q[2] / n
    z = q[3] / n
    return wp.mat33(
        1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
        2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
        2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y),
    )


@wp.func
def rotation_part(m: wp.mat44) -> wp.mat33:
    """Upper-left 3x3 block of a homogeneous transform."""
    return wp.mat33(m[0, 0], m[0, 1], m[0, 2], m[1, 0], m[1, 1], m[1, 2], m[2, 0], m[2, 1], m[2, 2])


@wp.func
def translation_part(m: wp.mat44) -> wp.vec3:
    """Last column (translation) of a homogeneous transform."""
    return wp.vec3(m[0, 3], m[1, 3], m[2, 3])


@wp.func
def world_covariance(isotropic: int, radius: float, scale: wp.vec3, quat: wp.vec4) -> wp.mat33:
    """World-frame 3D covariance: r^2 I (isotropic) or R diag(s^2) R^T, in m^2."""
    if isotropic != 0:
        r2 = radius * radius
        return wp.mat33(r2, 0.0, 0.0, 0.0, r2, 0.0, 0.0, 0.0, r2)
    m = rotation_from_wxyz(quat) * wp.diag(scale)
    return m * wp.transpose(m)


@wp.func
def gaussian_shape(isotropic: int, radii: wp.array(dtype=float), scales: wp.array(dtype=wp.vec3),
                   quats: wp.array(dtype=wp.vec4), g: int):
    """(radius, scale, quat) of Gaussian g: its radius (metres) when isotropic, else its scales (metres)
    and wxyz quaternion; the arrays of the other kind are empty and not read."""
    radius = float(0.0)
    scale = wp.vec3()
    quat = wp.vec4()
    if isotropic != 0:
        radius = radii[g]
    else:
        scale = scales[g]
        quat = quats[g]
    return radius, scale, quat


@wp.func
def fov_limits(width: int, height: int, intr: wp.vec4) -> wp.vec4:
    """(x/z low, x/z high, y/z low, y/z high) of the field of view widened by FOV_MARGIN."""
    fx = intr[0]
    fy = intr[1]
    cx = intr[2]
    cy = intr[3]
    mx = FOV_MARGIN * float(width) / (2.0 * fx)
    my = FOV_MARGIN * float(height) / (2.0 * fy)
    return wp.vec4(-(cx / fx + mx), (float(width) - cx) / fx + mx, -(cy / fy + my), (float(height) - cy) / fy + my)


@wp.func
def projection_jacobian(p: wp.vec3, intr: wp.vec4, lim: wp.vec4) -> wp.mat33:
    """EWA Jacobian of the pinhole projection at p (camera frame), as a 3x3 with a zero last row."""
    z = p[2]
    u = wp.clamp(p[0] / z, lim[0], lim[1])
    v = wp.clamp(p[1] / z, lim[2], lim[3])
    fx = intr[0]
    fy = intr[1]
    return wp.mat33(fx / z, 0.0, -fx * u / z, 0.0, fy / z, -fy * v / z, 0.0, 0.0, 0.0)


@wp.func
def opacity_cutoff(opacity: float) -> float:
    """Largest s at which alpha = min(ALPHA_MAX, o exp(-s)) still reaches ALPHA_MIN, capped at S_CUTOFF."""
    return wp.min(S_CUTOFF, wp.log(opacity / ALPHA_MIN))


@wp.func
def binning_cutoff(opacity: float) -> float:
    """The cutoff binning uses: the compositing cutoff with a little slack against rounding."""
    s = opacity_cutoff(opacity)
    return s + BINNING_SLACK * (1.0 + s)


@wp.func
def quadratic_form(conic: wp.vec3, dx: float, dy: float) -> float:
    """s = d^T Q d / 2 for d = (dx, dy) and the conic Q = [[a, b], [b, c]] stored as (a, b, c)."""
    return 0.5 * (conic[0] * dx * dx + conic[2] * dy * dy) + conic[1] * dx * dy


@wp.func
def screen_extent(conic: wp.vec3, cutoff: float) -> wp.vec2:
    """Half-sizes (px) of the axis-aligned box around the ellipse s <= cutoff."""
    det = conic[0] * conic[2] - conic[1] * conic[1]
    return wp.vec2(wp.sqrt(2.0 * cutoff * conic[2] / det), wp.sqrt(2.0 * cutoff * conic[0] / det))


@wp.func
def edge_minimum(conic: wp.vec3, d_fixed: float, lo: float, hi: float, fixed_is_x: int) -> float:
    """Smallest s on a rectangle edge: one coordinate of d fixed, the other free in [lo, hi]."""
    if fixed_is_x != 0:
        t = wp.clamp(-conic[1] * d_fixed / conic[2], lo, hi)
        return quadratic_form(conic, d_fixed, t)
    t = wp.clamp(-conic[1] * d_fixed / conic[0], lo, hi)
    return quadratic_form(conic, t, d_fixed)


@wp.func
def rect_minimum(conic: wp.vec3, mean: wp.vec2, x0: float, x1: float, y0: float, y1: float) -> float:
    """Smallest s over the rectangle [x0, x1] x [y0, y1] (pixel centres): 0 if the mean is inside.

    s is convex, so outside the rectangle its minimum lies on the boundary: the best of the four edges.
    """
    if mean[0] >= x0 and mean[0] <= x1 and mean[1] >= y0 and mean[1] <= y1:
        return 0.0
    lx = x0 - mean[0]
    hx = x1 - mean[0]
    ly = y0 - mean[1]
    hy = y1 - mean[1]
    s = edge_minimum(conic, lx, ly, hy, 1)
    s = wp.min(s, edge_minimum(conic, hx, ly, hy, 1))
    s = wp.min(s, edge_minimum(conic, ly, lx, hx, 0))
    s = wp.min(s, edge_minimum(conic, hy, lx, hx, 0))
    return s


@wp.func
def is_finite3(v: wp.vec3) -> bool:
    """True if all three components are finite."""
    return wp.isfinite(v[0]) and wp.isfinite(v[1]) and wp.isfinite(v[2])


@wp.func
def tile_pixel_compact(camera_tile: int, in_tile: int, tiles_x: int, tiles_per_camera: int) -> wp.vec3i:
    """(camera, x, y) of pixel `in_tile` of tile `camera_tile`, each run of 32 (one CUDA warp) an 8 x 4
    block of the tile (the blocks row-major, two across): a warp's pixels as compact as 32 can be, so a
    small Gaussian reaches fewer warps than a 16 x 2 strip would give it."""
    c = camera_tile / tiles_per_camera
    tile = camera_tile - c * tiles_per_camera
    ty = tile / tiles_x
    tx = tile - ty * tiles_x
    warp = in_tile / 32
    lane = in_tile - warp * 32
    x = (warp % 2) * 8 + lane % 8
    y = (warp / 2) * 4 + lane / 8
    return wp.vec3i(c, tx * TILE_SIZE + x, ty * TILE_SIZE + y)


@wp.func
def tile_pixel(camera_tile: int, in_tile: int, tiles_x: int, tiles_per_camera: int) -> wp.vec3i:
    """(camera, x, y) of pixel `in_tile` (row-major in its 16 x 16 tile) of tile `camera_tile`."""
    c = camera_tile / tiles_per_camera
    tile = camera_tile - c * tiles_per_camera
    ty = tile / tiles_x
    tx = tile - ty * tiles_x
    return wp.vec3i(c, tx * TILE_SIZE + in_tile % TILE_SIZE, ty * TILE_SIZE + in_tile / TILE_SIZE)


@wp.func
def part_tile_pixel(part_tile: int, lane: int, tile_offset: int, tile_stride: int, tiles_x: int,
                    tiles_per_camera: int) -> wp.vec4i:
    """(camera tile, camera, x, y) of thread `lane` of block `part_tile` of a launch over every
    tile_stride-th tile from tile_offset, one thread per pixel (how CPU threads share a render's tiles)."""
    camera_tile = tile_offset + part_tile * tile_stride
    where = tile_pixel(camera_tile, lane, tiles_x, tiles_per_camera)
    return wp.vec4i(camera_tile, where[0], where[1], where[2])
