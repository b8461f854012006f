"""The fused losses' CUDA block path (256 threads a block, shared-memory tile sums, one atomic per block),
run on the CPU with Warp's emulated blocks (wp.config.enable_cpu_blocks) against the torch losses.

The CPU tests elsewhere run these kernels one thread a block, where a tile reduction is trivial; this runs
the form CUDA runs, with a partial last block. The switch changes how Warp compiles CPU modules, so it runs
in a fresh interpreter.
"""

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]

SCRIPT = textwrap.dedent("""
    import warp as wp
    wp.config.enable_cpu_blocks = True
    import torch
    import neds_slam.slam.fused as fused
    from neds_slam.slam.losses import mapping_loss, tracking_loss

    assert fused._loss_block(torch.device("cpu")) == fused.LOSS_BLOCK
    height, width = 37, 29  # 1073 pixels: four full blocks of 256 and a partial one
    g = torch.Generator().manual_seed(3)
    rendered_color = torch.rand(height, width, 3, generator=g)
    rendered_depth = torch.rand(height, width, generator=g) * 3
    rendered_alpha = torch.rand(height, width, generator=g)
    color = torch.rand(height, width, 3, generator=g)
    depth = torch.rand(height, width, generator=g) * 3
    depth[torch.rand(height, width, generator=g) < 0.2] = 0.0

    def compare(name, fused_fn, torch_fn, inputs, observed, **kw):
        leaves = [t.clone().requires_grad_(True) for t in inputs]
        got = fused_fn(*leaves, *observed, **kw)
        got_grads = torch.autograd.grad(got, leaves, allow_unused=True)
        leaves = [t.clone().requires_grad_(True) for t in inputs]
        want = torch_fn(*leaves, *observed, **kw)
        want_grads = torch.autograd.grad(want, leaves, allow_unused=True)
        rel = abs(float(got) - float(want)) / abs(float(want))
        assert rel < 1e-5, f"{name}: loss {float(got)} vs {float(want)}"
        for i, (a, b) in enumerate(zip(got_grads, want_grads)):
            if b is None:  # the torch loss does not use this input (alpha outside normalise_depth)
                assert a is None or float(a.abs().max()) == 0.0, f"{name}: gradient {i} should be zero"
                continue
            err = float((a - b).norm() / b.norm())
            assert err < 1e-4, f"{name}: gradient {i} relative error {err:.2e}"
        print(name, "ok", rel)

    for normalise in (False, True):
        compare(f"tracking normalise_depth={normalise}", fused.fused_tracking_loss, tracking_loss,
                [rendered_color, rendered_depth, rendered_alpha], [color, depth], silhouette_threshold=0.3,
                color_weight=0.5, depth_weight=1.0, normalise_depth=normalise)
    compare("mapping", fused.fused_mapping_loss, mapping_loss, [rendered_color, rendered_depth], [color, depth],
            color_weight=0.9, depth_weight=0.1, l1_weight=0.8)
""")


def test_loss_kernels_in_cuda_sized_blocks_match_torch():
    """Tracking (both depth modes) and mapping losses and gradients, 256-thread blocks, partial last block."""
    result = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.count(" ok ") == 3, result.stdout
