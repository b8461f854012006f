"""Visibility-only compositing: each Gaussian's largest blend weight over the image, nothing else.

The same front-to-back walk as composite.py (blend.py's step: the same cut-offs, the same early stop),
without colours, depth or per-pixel state, and without a backward: what view-consistency pruning needs
from a virtual view, at a fraction of a render's cost (no channel loads, no image writes, nothing kept
for a backward).
"""

import warp as wp

from .blend import blend_step, is_saturated
from .geometry import part_tile_pixel, quadratic_form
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
    at = part_tile_pixel(part_tile, lane, tile_offset, tile_stride, tiles_x, tiles_per_camera)
    if at[2] >= width or at[3] >= height:
        return
    fx = float(at[2])
    fy = float(at[3])
    transmittance = float(1.0)
    for k in range(ranges[at[0], 0], ranges[at[0], 1]):
        ci = sorted_ids[k]
        mean = means2d[ci]
        opacity = opacities[ci - at[1] * num_gaussians]
        step = blend_step(opacity, quadratic_form(conics[ci], fx - mean[0], fy - mean[1]), transmittance)
        if step[0] == 0.0:
            continue  # does not reach this pixel
        if is_saturated(step):
            break
        if step[0] > out_visibility[ci]:
            atomic_max_nonnegative(out_visibility, ci, step[0])
        transmittance = step[1]
