"""neds_slam.slam.map.adam: the per-row Adam step equals the Adam formula with a step count per row."""

import pytest
import torch

from neds_slam.slam.map.adam import adam_rows_step


def _reference_adam(param, m, v, step, grad, lr, betas, eps, clamp):
    beta1, beta2 = betas
    t = (step + 1.0).view(-1, *([1] * (param.dim() - 1)))
    m = beta1 * m + (1 - beta1) * grad
    v = beta2 * v + (1 - beta2) * grad * grad
    p = param - lr * (m / (1 - beta1 ** t)) / (v.sqrt() / (1 - beta2 ** t).sqrt() + eps)
    return (p.clamp(*clamp) if clamp else p), m, v


@pytest.mark.parametrize("width, clamp", [(None, None), (3, (0.0, 1.0))])
def test_adam_rows_step_matches_formula(device, width, clamp):
    """Per-row step counts, both moments and the optional clamp, three steps in a row, as the formula."""
    g = torch.Generator().manual_seed(7)
    shape = (9,) if width is None else (9, width)
    param = torch.rand(shape, generator=g).to(device)
    m, v = torch.zeros_like(param), torch.zeros_like(param)
    step = torch.tensor([0.0, 1, 2, 5, 0, 0, 3, 9, 1], device=device)
    want = (param.clone(), m.clone(), v.clone())
    for _ in range(3):
        grad = torch.randn(shape, generator=g).to(device)
        want = _reference_adam(*want, step, grad, 0.05, (0.9, 0.999), 1e-15, clamp)
        adam_rows_step(param, m, v, step, grad, lr=0.05, betas=(0.9, 0.999), eps=1e-15, clamp=clamp)
        step += 1
    for got, expected in zip((param, m, v), want):
        torch.testing.assert_close(got, expected, rtol=1e-5, atol=1e-6)
    if clamp:
        assert param.min() >= 0 and param.max() <= 1


def test_adam_rows_step_refuses_mismatched_shapes(device):
    """Moments, gradient and step counts must match the parameter's rows."""
    param = torch.zeros(4, 3, device=device)
    with pytest.raises(ValueError, match="grad"):
        adam_rows_step(param, torch.zeros_like(param), torch.zeros_like(param), torch.zeros(4, device=device),
                       torch.zeros(4, 2, device=device), lr=0.1, betas=(0.9, 0.999), eps=1e-8)
    with pytest.raises(ValueError, match="step"):
        adam_rows_step(param, torch.zeros_like(param), torch.zeros_like(param), torch.zeros(3, device=device),
                       torch.zeros_like(param), lr=0.1, betas=(0.9, 0.999), eps=1e-8)
