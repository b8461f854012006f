"""The rendering rules, in one place, so every kernel (and the docs) agree on them."""

import warp as wp

TILE_SIZE = wp.constant(16)
"""Pixels per tile side; a tile is TILE_SIZE x TILE_SIZE pixels and one thread block of 256 threads."""
PIXELS_PER_TILE = wp.constant(256)

ALPHA_MIN = wp.constant(1.0 / 255.0)
"""A Gaussian reaches a pixel only if its alpha there is at least this."""
ALPHA_MAX = wp.constant(0.99)
"""Alpha is clamped to this, so transmittance never hits zero and the backward can divide by 1 - alpha."""
S_CUTOFF = wp.constant(4.5)
"""Largest Mahalanobis half-square s = d^T S^-1 d / 2 that reaches a pixel: the 3-sigma ellipse."""
T_MIN = wp.constant(1.0e-4)
"""Compositing stops before the Gaussian that would bring transmittance below this."""
BLUR_PX2 = wp.constant(0.3)
"""Added to the 2D covariance diagonal (px^2): every splat covers about a pixel, as in 3DGS and gsplat."""
FOV_MARGIN = wp.constant(0.3)
"""x/z and y/z are clamped to the field of view widened by this fraction before the EWA Jacobian."""
BINNING_SLACK = wp.constant(1.0e-4)
"""Binning uses a cutoff this much larger than compositing so rounding never drops a reached tile."""
