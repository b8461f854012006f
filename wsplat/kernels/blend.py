"""The compositing rule: one splat's step at one pixel, front to back, and its adjoint, back to front.

Every compositing kernel (composite.py, composite_batched.py, visibility.py) and both backwards take
their cut-offs, weights, saturation and adjoints from here, so the rule is written once and the forward
and the backward cannot drift apart. The constants are in constants.py; docs/wsplat.md states the rule.

Forward, per pixel, over its tile's splats in depth order with transmittance T = 1 at the start:
    alpha = min(ALPHA_MAX, opacity exp(-s))  where s <= S_CUTOFF and alpha >= ALPHA_MIN, else the splat
                                             does not reach the pixel
    weight = alpha T,  T <- T (1 - alpha)    unless that would bring T below T_MIN: then the pixel is
                                             saturated and this splat and every later one are left out
The backward walks the same splats from the pixel's last contributor to its first, recovering T by
division (alpha <= ALPHA_MAX keeps it stable) and what lies behind each splat as a running blend.
"""

from typing import Any

import warp as wp

from .constants import ALPHA_MAX, ALPHA_MIN, S_CUTOFF, T_MIN
from .warp_reduce import fast_exp


@wp.func
def reached_alpha(opacity: float, s: float) -> wp.vec2:
    """(alpha, exp(-s)) of a splat of `opacity` at a pixel it meets at Mahalanobis half-square s; alpha is
    0 where the splat does not reach the pixel (s beyond S_CUTOFF, or alpha below ALPHA_MIN). exp(-s) is
    what the adjoint needs (0 where s is beyond the cut-off: it is not computed there)."""
    alpha = float(0.0)
    e = float(0.0)
    if s <= S_CUTOFF:
        e = fast_exp(-s)
        alpha = wp.min(ALPHA_MAX, opacity * e)
        if alpha < ALPHA_MIN:
            alpha = 0.0
    return wp.vec2(alpha, e)


@wp.func
def blend_step(opacity: float, s: float, transmittance: float) -> wp.vec2:
    """(weight, transmittance behind) of a splat at a pixel with `transmittance` T in front of it:
    (alpha T, T (1 - alpha)), which is exactly (0, T) where it does not reach the pixel (alpha 0; a reached
    splat's weight is at least ALPHA_MIN T_MIN > 0). See is_saturated."""
    alpha = reached_alpha(opacity, s)[0]
    return wp.vec2(alpha * transmittance, transmittance * (1.0 - alpha))


@wp.func
def is_saturated(step: wp.vec2) -> bool:
    """True where a reached splat's blend_step brings the transmittance below T_MIN: compositing stops
    before this splat (it is left out, with every later one). Test reaching (weight > 0) first: a splat
    that does not reach the pixel never saturates it, and most of a tile's splats don't reach a pixel."""
    return step[1] < T_MIN


@wp.func
def unblend(alpha: float, transmittance_behind: float) -> float:
    """The transmittance in front of a reached splat, from the one behind it (the backward's direction)."""
    return transmittance_behind / (1.0 - alpha)


@wp.func
def seen_through(alpha: float, value: Any, behind: Any):
    """What lies behind the next splat forward, once this splat (alpha, value) is passed walking back to
    front: alpha value + (1 - alpha) behind. `behind` starts at zero behind the last contributor (the
    background enters the adjoint through the final transmittance instead)."""
    return alpha * value + (1.0 - alpha) * behind


@wp.func
def alpha_adjoint(alpha: float, transmittance: float, final_transmittance: float, color: Any, behind_color: Any,
                  adj_color: Any, depth: float, behind_depth: float, adj_depth: float, adj_alpha_net: float) -> float:
    """d loss / d alpha of one reached splat: through its own weight (alpha T), through what it hides
    (behind_*), and through the pixel's silhouette and background, where `adj_alpha_net` is the pixel's
    alpha adjoint less dot(background, adj_color). `transmittance` is the one in front of the splat."""
    through_weights = transmittance * (wp.dot(color - behind_color, adj_color) + (depth - behind_depth) * adj_depth)
    return through_weights + (final_transmittance / (1.0 - alpha)) * adj_alpha_net


@wp.func
def splat_adjoint(adj_alpha: float, alpha: float, e: float, opacity: float, conic: wp.vec3, dx: float, dy: float):
    """(adj mean vec2, adj conic vec3, adj opacity) of alpha = min(ALPHA_MAX, opacity e), e = exp(-s), with
    s = quadratic_form(conic, dx, dy) and (dx, dy) = pixel - mean; all zero where alpha was clamped at
    ALPHA_MAX (it does not depend on them there)."""
    if opacity * e >= ALPHA_MAX:
        return wp.vec2(), wp.vec3(), 0.0
    adj_s = -adj_alpha * alpha
    adj_mean = wp.vec2(-adj_s * (conic[0] * dx + conic[1] * dy), -adj_s * (conic[1] * dx + conic[2] * dy))
    adj_conic = wp.vec3(0.5 * adj_s * dx * dx, adj_s * dx * dy, 0.5 * adj_s * dy * dy)
    return adj_mean, adj_conic, adj_alpha * e
