"""One Adam step over the rows of a per-Gaussian quantity, with a step count per row (per Gaussian).

Each element i, j of a [N, W] parameter: with t = step[i] + 1 (the row's count after this step),
    m = beta1 m + (1 - beta1) g,  v = beta2 v + (1 - beta2) g^2,
    p -= lr (m / (1 - beta1^t)) / (sqrt(v) / sqrt(1 - beta2^t) + eps),
then p is clamped to [lo, hi] when `clamp` is set. The caller adds 1 to step once all quantities of the
step are done (every quantity's launch reads the same count).
"""

import warp as wp


@wp.kernel(enable_backward=False)
def adam_rows(
    grad: wp.array2d(dtype=float),
    step: wp.array(dtype=float),
    lr: float,
    beta1: float,
    beta2: float,
    eps: float,
    clamp: int,
    lo: float,
    hi: float,
    param: wp.array2d(dtype=float),
    exp_avg: wp.array2d(dtype=float),
    exp_avg_sq: wp.array2d(dtype=float),
):
    i, j = wp.tid()
    t = step[i] + 1.0
    g = grad[i, j]
    m = beta1 * exp_avg[i, j] + (1.0 - beta1) * g
    v = beta2 * exp_avg_sq[i, j] + (1.0 - beta2) * g * g
    exp_avg[i, j] = m
    exp_avg_sq[i, j] = v
    bias1 = 1.0 - wp.pow(beta1, t)
    bias2_sqrt = wp.sqrt(1.0 - wp.pow(beta2, t))
    p = param[i, j] - lr * (m / bias1) / (wp.sqrt(v) / bias2_sqrt + eps)
    if clamp != 0:
        p = wp.clamp(p, lo, hi)
    param[i, j] = p
