"""Visibility-only compositing: each Gaussian's largest blend weight over the image, nothing else.

The same front-to-back walk as composite.py (the same cut-offs, the same early stop), without colours,
depth or per-pixel state, and without a backward: what view-consistency pruning needs from a virtual
view, at a fraction of a render's cost (no channel loads, no image writes, no tape).
"""

import warp as wp

from .constants import ALPHA_MIN, S_CUTOFF, T_MIN
from .geometry import gaussian_alpha, quadratic_form, tile_pixel
from .warp_reduce import atomic_max_nonnegative


@wp.kernel(enable_backward=False, module="unique")
def visibility_tiles_kernel(
    ranges: wp.array2d(dtype=wp.int32),
    sorted_ids: wp.array(dtype=wp.int32),
    means2d: wp.array(dtype=wp.vec2),
    conics: wp.array(dtype=wp.vec3),
    opacities: wp.array(dtype=float),
    num_gaussians: int,
    width: int,
    height: int,
    tiles_x: int,
    tiles_per_camera: int,
    tile_offset: int,
    tile_stride: int,
    out_visibility: wp.array(dtype=float),
):
    """One thread per pixel of every tile_stride-th tile from tile_offset; out_visibility [C*N] must be
    zero-filled (the running max of w_i = alpha_i T_i per camera and Gaussian)."""
    part_tile, lane = wp.tid()
    camera_tile = tile_offset + part_tile * tile_stride
    where = tile_pixel(camera_tile, lane, tiles_x, tiles_per_camera)
    c = where[0]
    px = where[1]
    py = where[2]
    if px >= width or py >= height:
        return
    fx = float(px)
    fy = float(py)
    transmittance = float(1.0)
    for k in range(ranges[camera_tile, 0], ranges[camera_tile, 1]):
        ci = sorted_ids[k]
        mean = means2d[ci]
        s = quadratic_form(conics[ci], fx - mean[0], fy - mean[1])
        if s > S_CUTOFF:
            continue
        alpha = gaussian_alpha(opacities[ci - c * num_gaussians], s)
        if alpha < ALPHA_MIN:
            continue
        next_t = transmittance * (1.0 - alpha)
        if next_t < T_MIN:
            break
        weight = alpha * transmittance
        if weight > out_visibility[ci]:
            atomic_max_nonnegative(out_visibility, ci, weight)
        transmittance = next_t
