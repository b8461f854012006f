"""Image metrics: PSNR of a known noise level, SSIM value, reference and gradients, depth L1, LPIPS."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from neds_slam.evaluation import image
from neds_slam.evaluation.image import depth_l1_cm, lpips, psnr, ssim


def test_psnr_known_noise():
    """Errors of +-0.1 everywhere give MSE 0.01, i.e. exactly 20 dB, for numpy and torch inputs."""
    target = np.full((8, 8, 3), 0.5)
    signs = np.where(np.indices((8, 8, 3)).sum(axis=0) % 2 == 0, 1.0, -1.0)
    pred = target + 0.1 * signs
    assert psnr(pred, target) == pytest.approx(20.0)
    assert psnr(torch.tensor(pred, dtype=torch.float32), torch.tensor(target)) == pytest.approx(20.0, abs=1e-5)
    assert psnr(target, target) == float("inf")


def reference_ssim(x: np.ndarray, y: np.ndarray) -> float:
    """Plain numpy SSIM with the full 2D 11x11 Gaussian window, looped over valid window positions."""
    g = np.exp(-((np.arange(11) - 5.0) ** 2) / (2 * 1.5**2))
    w = np.outer(g, g) / np.outer(g, g).sum()
    c1, c2 = 0.01**2, 0.03**2
    values = []
    for c in range(x.shape[2]):
        for i in range(x.shape[0] - 10):
            for j in range(x.shape[1] - 10):
                a, b = x[i : i + 11, j : j + 11, c], y[i : i + 11, j : j + 11, c]
                ma, mb = (w * a).sum(), (w * b).sum()
                va, vb = (w * a * a).sum() - ma**2, (w * b * b).sum() - mb**2
                cov = (w * a * b).sum() - ma * mb
                values.append((2 * ma * mb + c1) * (2 * cov + c2) / ((ma**2 + mb**2 + c1) * (va + vb + c2)))
    return float(np.mean(values))


def test_ssim_identity_and_reference(device: torch.device):
    """SSIM of an image with itself is 1; of two random images it matches an independent loop reference."""
    rng = np.random.default_rng(0)
    x, y = rng.random((14, 15, 3)), rng.random((14, 15, 3))
    tx, ty = torch.tensor(x, device=device), torch.tensor(y, device=device)
    assert ssim(tx, tx).item() == pytest.approx(1.0, abs=1e-12)
    assert ssim(tx, ty).item() == pytest.approx(reference_ssim(x, y), abs=1e-10)


def test_ssim_constant_images():
    """Constant images a and b give (2ab + C1) / (a^2 + b^2 + C1) by hand (no variance terms)."""
    a, b = 0.3, 0.6
    value = ssim(torch.full((12, 12, 3), a, dtype=torch.float64), torch.full((12, 12, 3), b, dtype=torch.float64)).item()
    c1 = 0.01**2
    assert value == pytest.approx((2 * a * b + c1) / (a * a + b * b + c1), abs=1e-9)


def test_ssim_batch_is_mean_of_images(device: torch.device):
    """A [B, H, W, 3] batch gives the mean of the per-image SSIMs (images of equal size)."""
    x = torch.rand(2, 16, 16, 3, generator=torch.Generator().manual_seed(1)).to(device)
    y = (x + 0.1 * torch.rand(2, 16, 16, 3, generator=torch.Generator().manual_seed(2)).to(device)).clamp(0, 1)
    expected = (ssim(x[0], y[0]) + ssim(x[1], y[1])) / 2
    assert ssim(x, y).item() == pytest.approx(expected.item(), abs=1e-6)


def test_ssim_gradients_match_finite_differences():
    """float64 gradcheck (fast mode: random directional derivatives) of SSIM w.r.t. both images."""
    gen = torch.Generator().manual_seed(0)
    x = torch.rand(12, 13, 3, dtype=torch.float64, generator=gen, requires_grad=True)
    y = torch.rand(12, 13, 3, dtype=torch.float64, generator=gen, requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: ssim(a, b), (x, y), fast_mode=True)


def test_one_minus_ssim_loss_descends(device: torch.device):
    """A few gradient steps on 1 - ssim move a noisy image towards the target."""
    target = torch.rand(16, 16, 3, generator=torch.Generator().manual_seed(3)).to(device)
    pred = (target + 0.3 * torch.randn(16, 16, 3, generator=torch.Generator().manual_seed(4)).to(device)).clamp(0, 1)
    pred.requires_grad_(True)
    before = 1 - ssim(pred, target).item()
    optimizer = torch.optim.SGD([pred], lr=5.0)
    for _ in range(10):
        optimizer.zero_grad()
        (1 - ssim(pred, target)).backward()
        optimizer.step()
    assert 1 - ssim(pred, target).item() < 0.5 * before


def test_ssim_shape_errors():
    """Mismatched shapes and images smaller than the window are errors."""
    with pytest.raises(ValueError, match="differ in shape"):
        ssim(torch.rand(16, 16, 3), torch.rand(16, 17, 3))
    with pytest.raises(ValueError, match="smaller than"):
        ssim(torch.rand(8, 16, 3), torch.rand(8, 16, 3))


def test_depth_l1_on_valid_pixels_only():
    """Errors 1 cm and 3 cm on valid pixels average to 2 cm; invalid (0) target pixels are ignored."""
    target = np.array([[1.0, 2.0], [0.0, 0.0]])
    pred = np.array([[1.01, 1.97], [5.0, 7.0]])
    assert depth_l1_cm(pred, target) == pytest.approx(2.0)
    assert depth_l1_cm(torch.tensor(pred), torch.tensor(target)) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="no valid"):
        depth_l1_cm(pred, np.zeros((2, 2)))


def test_lpips_unavailable_without_weights(tmp_path: Path):
    """No weights file gives None (never an estimate); a missing file gives None with a warning."""
    image = np.random.default_rng(0).random((32, 32, 3))
    assert lpips(image, image) is None
    with pytest.warns(UserWarning, match="not found"):
        assert lpips(image, image, weights_path=tmp_path / "alex.pth") is None


def fake_lpips_weights(path: Path, *, lpips_names: bool = False) -> None:
    """A weights file of the documented layout with random (not the published) values."""
    gen = torch.Generator().manual_seed(0)
    shapes = {0: (64, 3, 11, 11), 3: (192, 64, 5, 5), 6: (384, 192, 3, 3), 8: (256, 384, 3, 3), 10: (256, 256, 3, 3)}
    slices = {0: 1, 3: 2, 6: 3, 8: 4, 10: 5}
    state = {}
    for i, shape in shapes.items():
        prefix = f"net.slice{slices[i]}.{i}" if lpips_names else f"features.{i}"
        state[f"{prefix}.weight"] = 0.05 * torch.randn(shape, generator=gen)
        state[f"{prefix}.bias"] = torch.zeros(shape[0])
    for k, i in enumerate(shapes):
        state[f"lin{k}.model.1.weight"] = torch.rand(1, shapes[i][0], 1, 1, generator=gen)
    torch.save(state, path)


def test_lpips_with_local_weights(tmp_path: Path):
    """With a weights file LPIPS is 0 for identical images, positive otherwise, in either key naming."""
    fake_lpips_weights(tmp_path / "tv.pth")
    fake_lpips_weights(tmp_path / "lp.pth", lpips_names=True)
    rng = np.random.default_rng(1)
    a, b = rng.random((64, 64, 3)), rng.random((64, 64, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert lpips(a, a, weights_path=tmp_path / "tv.pth") == pytest.approx(0.0, abs=1e-7)
        distance = lpips(a, b, weights_path=tmp_path / "tv.pth")
    assert distance > 0
    assert lpips(a, b, weights_path=tmp_path / "lp.pth") == pytest.approx(distance, rel=1e-6)


def test_lpips_incomplete_weights_file(tmp_path: Path):
    """A weights file missing the linear heads gives None with a warning."""
    torch.save({"features.0.weight": torch.zeros(64, 3, 11, 11)}, tmp_path / "bad.pth")
    image = np.zeros((64, 64, 3))
    with pytest.warns(UserWarning, match="unusable"):
        assert lpips(image, image, weights_path=tmp_path / "bad.pth") is None


def test_splatam_psnr_masks_both_images_and_averages_over_every_pixel():
    """2 x 2 image, depth valid on the top row; an error of 0.1 in every channel of one valid pixel and of
    0.5 on an invalid one. SplaTAM's way: the invalid pixels are zeroed in both images, so the MSE is
    3 x 0.01 / 12 = 0.0025 over all 12 values and PSNR = 10 log10(400) = 26.02 dB; the whole-image PSNR
    also sees the invalid pixel's error."""
    target = torch.full((2, 2, 3), 0.5)
    pred = target.clone()
    pred[0, 0] += 0.1
    pred[1, 1] += 0.5
    depth = torch.tensor([[1.0, 2.0], [0.0, 0.0]])
    splatam = image.psnr(image.depth_masked(pred, depth), image.depth_masked(target, depth))
    assert splatam == pytest.approx(10 * math.log10(1 / 0.0025), abs=1e-5)  # float32 images
    whole = image.psnr(pred, target)
    assert whole == pytest.approx(10 * math.log10(12 / (3 * 0.01 + 3 * 0.25)), abs=1e-5)  # float32 images
