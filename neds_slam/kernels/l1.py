"""The L1 term's derivative, shared by the fused tracking and mapping losses."""

import warp as wp


@wp.func
def sign_or_zero(x: float) -> float:
    """d|x|/dx as torch's abs backward takes it: the sign of x, and 0 at x = 0 (a subgradient)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0
