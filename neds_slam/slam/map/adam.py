"""The map's per-row Adam step as one Warp kernel per trainable quantity (`neds_slam.kernels.adam`).

Written as torch operations the step was ~12 small operations per quantity, ~50 per mapping iteration,
each costing the host several microseconds; `GaussianMap.adam_step` calls this once per quantity.
The tests hold it to the Adam formula.
"""

from __future__ import annotations

import torch

from neds_slam.kernels.adam import adam_rows
from wsplat import launcher


def _rows(t: torch.Tensor) -> torch.Tensor:
    """[N] or [N, W] as [N, W]."""
    return t.view(t.shape[0], -1)


def adam_rows_step(param: torch.Tensor, exp_avg: torch.Tensor, exp_avg_sq: torch.Tensor, step: torch.Tensor,
                   grad: torch.Tensor, *, lr: float, betas: tuple[float, float], eps: float,
                   clamp: tuple[float, float] | None = None) -> None:
    """One Adam step in place on `param` [N, ...] and its moments (same shape), with per-row counts
    step [N] (float, the count before this step; not changed here: add 1 once every quantity is done).
    Optionally clamps the result to clamp = (lo, hi). All contiguous float32 on one device."""
    for name, t in (("param", param), ("exp_avg", exp_avg), ("exp_avg_sq", exp_avg_sq), ("grad", grad)):
        if t.shape != param.shape or t.dtype != torch.float32 or not t.is_contiguous():
            raise ValueError(f"{name}: expected contiguous float32 {list(param.shape)}, got {t.dtype} {list(t.shape)}")
    if step.shape != param.shape[:1]:
        raise ValueError(f"step: expected shape [{param.shape[0]}], got {list(step.shape)}")
    lo, hi = clamp if clamp is not None else (0.0, 0.0)
    view = launcher.array_view
    launcher.launch(
        adam_rows, (param.shape[0], _rows(param).shape[1]),
        [view(_rows(grad)), view(step), float(lr), float(betas[0]), float(betas[1]), float(eps),
         int(clamp is not None), float(lo), float(hi)],
        [view(_rows(param)), view(_rows(exp_avg)), view(_rows(exp_avg_sq))],
        launcher.warp_device(param.device))
