"""Image metrics: PSNR, SSIM (also a differentiable training loss), depth L1 and LPIPS.

Definitions (images in [0, 1], channels last):
* PSNR = 10 log10(1 / MSE), MSE over every pixel and channel.
* SSIM: Wang et al. 2004 with an 11x11 Gaussian window (sigma 1.5), C1 = (0.01 L)^2, C2 = (0.03 L)^2,
  L = data range (1); local statistics over the valid region only (no padding), averaged over
  positions, channels and batch.
* Depth L1 in cm: mean |pred - target| over pixels with target > 0.
* LPIPS (Zhang et al. 2018, AlexNet, v0.1 linear heads): computed only from a local weights file; None
  otherwise, never estimated.
"""

from __future__ import annotations

import functools
import warnings
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

ArrayLike = np.ndarray | torch.Tensor

#: SSIM's Gaussian window: side and standard deviation in pixels. With SSIM_K1 and SSIM_K2 these are
#: Wang, Bovik, Sheikh and Simoncelli's values ("Image quality assessment: from error visibility to
#: structural similarity", IEEE TIP 2004), which 3DGS and SplaTAM train with and report SSIM by.
SSIM_WINDOW_PX = 11
SSIM_SIGMA_PX = 1.5

#: SSIM's stabilising constants are C1 = (SSIM_K1 L)^2 and C2 = (SSIM_K2 L)^2 for images of range L (Wang
#: et al. 2004): they keep the ratios finite where the local means or variances are near zero.
SSIM_K1 = 0.01
SSIM_K2 = 0.03


def _as_float64(name: str, image: ArrayLike) -> np.ndarray:
    if isinstance(image, torch.Tensor):
        return image.detach().to("cpu", torch.float64).numpy()
    return np.asarray(image, dtype=np.float64)


def psnr(pred: ArrayLike, target: ArrayLike, *, max_value: float = 1.0) -> float:
    """Peak signal-to-noise ratio in dB.

    Args:
        pred: [..., H, W, 3] rendered image in [0, max_value], numpy or torch.
        target: Same shape, the reference image.
        max_value: Peak value (1 for images in [0, 1]).

    Returns:
        10 log10(max_value^2 / MSE); inf for identical images.
    """
    a, b = _as_float64("pred", pred), _as_float64("target", target)
    if a.shape != b.shape:
        raise ValueError(f"pred {a.shape} and target {b.shape} differ in shape")
    mse = float(np.mean((a - b) ** 2))
    return float("inf") if mse == 0.0 else float(10.0 * np.log10(max_value**2 / mse))


def depth_masked(image: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
    """image [H, W, 3] with the pixels of invalid depth (depth [H, W] == 0) set to 0: SplaTAM scores PSNR
    and SSIM on the rendered and measured images both multiplied by the valid-depth mask, averaging over
    every pixel (the zeroed ones count as exact), which reads higher than a PSNR over the whole image."""
    return image * (depth > 0).unsqueeze(-1).to(image.dtype)


def _gaussian_window(window_size: int, sigma: float, like: torch.Tensor) -> torch.Tensor:
    return ssim_window(window_size, sigma, like.dtype, like.device)


@functools.lru_cache(maxsize=16)
def ssim_window(window_size: int, sigma: float, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """The normalised 1-D Gaussian window, made once per size and device (mapping calls SSIM every
    iteration, and five small launches a call add up)."""
    with torch.inference_mode(False):  # a window first made under inference_mode must serve training too
        x = torch.arange(window_size, dtype=torch.float64) - (window_size - 1) / 2
        g = torch.exp(-(x**2) / (2 * sigma**2))
        return (g / g.sum()).to(device=device, dtype=dtype)


def _blur(x: torch.Tensor, window: torch.Tensor) -> torch.Tensor:
    """Separable valid-mode Gaussian filter of [B, C, H, W], channel by channel."""
    channels = x.shape[1]
    k = window.numel()
    x = F.conv2d(x, window.view(1, 1, 1, k).expand(channels, 1, 1, k), groups=channels)
    return F.conv2d(x, window.view(1, 1, k, 1).expand(channels, 1, k, 1), groups=channels)


def _to_bchw(name: str, image: ArrayLike) -> torch.Tensor:
    tensor = image if isinstance(image, torch.Tensor) else torch.as_tensor(np.asarray(image, dtype=np.float32))
    if tensor.ndim == 3:
        tensor = tensor.unsqueeze(0)
    if tensor.ndim != 4:
        raise ValueError(f"{name} must be [H, W, C] or [B, H, W, C], got shape {tuple(tensor.shape)}")
    if not tensor.is_floating_point():
        raise ValueError(f"{name} must be a float tensor, got {tensor.dtype}")
    return tensor.permute(0, 3, 1, 2)


def ssim(pred: ArrayLike, target: ArrayLike, *, data_range: float = 1.0, window_size: int = SSIM_WINDOW_PX,
         sigma: float = SSIM_SIGMA_PX) -> torch.Tensor:
    """Structural similarity, differentiable in torch (the mapping loss uses 1 - ssim).

    Args:
        pred: float [H, W, C] or [B, H, W, C] image in [0, data_range], on any device.
        target: Same shape, device and dtype.
        data_range: Value range L of the images.
        window_size: Side of the Gaussian window in pixels (H and W must be at least this).
        sigma: Standard deviation of the Gaussian window in pixels.

    Returns:
        Scalar tensor: mean SSIM (1 for identical images), with gradients to both inputs.
    """
    x, y = _to_bchw("pred", pred), _to_bchw("target", target)
    if x.shape != y.shape:
        raise ValueError(f"pred {tuple(x.shape)} and target {tuple(y.shape)} differ in shape")
    if min(x.shape[-2:]) < window_size:
        raise ValueError(f"images of {x.shape[-1]}x{x.shape[-2]} are smaller than the {window_size}-pixel window")
    window = _gaussian_window(window_size, sigma, x)
    c1, c2 = (SSIM_K1 * data_range) ** 2, (SSIM_K2 * data_range) ** 2
    # The five local statistics in one pair of convolutions (channels stacked) instead of five pairs.
    stats = _blur(torch.cat([x, y, x * x, y * y, x * y], dim=1), window)
    mu_x, mu_y, blur_xx, blur_yy, blur_xy = stats.split(x.shape[1], dim=1)
    var_x = blur_xx - mu_x**2
    var_y = blur_yy - mu_y**2
    cov = blur_xy - mu_x * mu_y
    ssim_map = ((2 * mu_x * mu_y + c1) * (2 * cov + c2)) / ((mu_x**2 + mu_y**2 + c1) * (var_x + var_y + c2))
    return ssim_map.mean()


def depth_l1_cm(pred: ArrayLike, target: ArrayLike) -> float:
    """Mean absolute depth error in centimetres over pixels with valid ground truth.

    Args:
        pred: [..., H, W] rendered depth in metres, numpy or torch.
        target: Same shape, ground-truth depth in metres; 0 (or less) marks invalid pixels.

    Returns:
        100 * mean |pred - target| over target > 0.
    """
    a, b = _as_float64("pred", pred), _as_float64("target", target)
    if a.shape != b.shape:
        raise ValueError(f"pred {a.shape} and target {b.shape} differ in shape")
    valid = b > 0
    if not np.any(valid):
        raise ValueError("target has no valid (> 0) depth pixel")
    return float(100.0 * np.mean(np.abs(a[valid] - b[valid])))


# --- LPIPS --------------------------------------------------------------------------------------------

# AlexNet convolutions as (in, out, kernel, stride, padding), at torchvision's `features.<index>`.
_ALEX_CONVS = {0: (3, 64, 11, 4, 2), 3: (64, 192, 5, 1, 2), 6: (192, 384, 3, 1, 1), 8: (384, 256, 3, 1, 1), 10: (256, 256, 3, 1, 1)}
_LPIPS_SHIFT = (-0.030, -0.088, -0.188)
_LPIPS_SCALE = (0.458, 0.448, 0.450)


class _AlexLpips(torch.nn.Module):
    """LPIPS with the AlexNet trunk: unit-normalised features of five ReLUs, squared differences
    weighted per channel by the learned linear heads, averaged over space, summed over layers."""

    def __init__(self) -> None:
        super().__init__()
        self.convs = torch.nn.ModuleDict({str(i): torch.nn.Conv2d(c_in, c_out, k, s, p) for i, (c_in, c_out, k, s, p) in _ALEX_CONVS.items()})
        self.lins = torch.nn.ParameterList([torch.nn.Parameter(torch.zeros(1, c[1], 1, 1)) for c in _ALEX_CONVS.values()])
        self.register_buffer("shift", torch.tensor(_LPIPS_SHIFT).view(1, 3, 1, 1))
        self.register_buffer("scale", torch.tensor(_LPIPS_SCALE).view(1, 3, 1, 1))

    def features(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = ((2 * x - 1) - self.shift) / self.scale
        taps = []
        for i in _ALEX_CONVS:
            if i in (3, 6):
                x = F.max_pool2d(x, 3, 2)
            x = F.relu(self.convs[str(i)](x))
            taps.append(x / (torch.sqrt((x * x).sum(dim=1, keepdim=True)) + 1e-10))
        return taps

    def forward(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        total = torch.zeros(x.shape[0], device=x.device, dtype=x.dtype)
        for lin, fx, fy in zip(self.lins, self.features(x), self.features(y)):
            total = total + ((fx - fy) ** 2 * lin).sum(dim=1).mean(dim=(1, 2))
        return total


def _rename_lpips_key(key: str) -> str:
    # The lpips package stores the trunk as net.slice<k>.<features index>; torchvision as features.<index>.
    parts = key.split(".")
    if parts[0] == "net" and parts[1].startswith("slice"):
        return "features." + ".".join(parts[2:])
    return key


@functools.lru_cache(maxsize=2)
def _load_lpips(path: str, mtime: float) -> _AlexLpips:
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch.load raises many kinds (UnpicklingError, EOFError, ...) for other files
        raise ValueError(f"not a torch weights file ({type(error).__name__})") from None
    if not isinstance(state, dict):
        raise ValueError(f"holds a {type(state).__name__}, not a state dict")
    state = {_rename_lpips_key(str(k)): v for k, v in state.items()}
    needed = ([f"features.{i}.{p}" for i in _ALEX_CONVS for p in ("weight", "bias")]
              + [f"lin{k}.model.1.weight" for k in range(5)])
    missing = [key for key in needed if not isinstance(state.get(key), torch.Tensor)]
    if missing:
        raise ValueError(f"no tensor {missing[0]}" + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""))
    model = _AlexLpips()
    for i in _ALEX_CONVS:
        model.convs[str(i)].weight.data.copy_(state[f"features.{i}.weight"])
        model.convs[str(i)].bias.data.copy_(state[f"features.{i}.bias"])
    for k, lin in enumerate(model.lins):
        lin.data.copy_(state[f"lin{k}.model.1.weight"])
    return model.eval()


def lpips_weights_problem(weights_path: str | Path) -> str | None:
    """Why `weights_path` cannot serve as LPIPS weights (missing, not a torch file, missing or misshapen
    tensors), or None when it can: a run checks its `run.lpips_weights` with this before its first frame."""
    if not str(weights_path).strip():  # an empty value would be the current folder: "not a file"
        return "an empty path (an unset variable?)"
    path = Path(weights_path)
    if not path.is_file():
        return "not found" if not path.exists() else "not a file"
    try:
        _load_lpips(str(path), path.stat().st_mtime)
    except (KeyError, RuntimeError, OSError, ValueError) as error:
        return str(error) or type(error).__name__
    return None


def lpips(pred: ArrayLike, target: ArrayLike, *, weights_path: str | Path | None = None) -> float | None:
    """LPIPS (AlexNet, v0.1) distance, or None when it cannot be computed.

    Nothing is downloaded: the weights come from `weights_path`, a torch state dict holding the AlexNet
    convolutions as `features.{0,3,6,8,10}.{weight,bias}` (torchvision names; the lpips package's
    `net.slice<k>.<i>` names are accepted too) and the linear heads as `lin{0..4}.model.1.weight`
    (docs/datasets.md says how to assemble one).

    Args:
        pred: [H, W, 3] or [B, H, W, 3] image in [0, 1], numpy or torch.
        target: Same shape, the reference image.
        weights_path: The local weights file; None (or a file that is missing or incomplete) gives None.

    Returns:
        Mean LPIPS over the batch (0 for identical images), or None.
    """
    if weights_path is None:
        return None
    path = Path(weights_path)
    if not path.is_file():
        warnings.warn(f"LPIPS weights {path} not found; LPIPS reported as unavailable", stacklevel=2)
        return None
    try:
        model = _load_lpips(str(path), path.stat().st_mtime)
    except (KeyError, RuntimeError, OSError, ValueError) as error:
        warnings.warn(f"LPIPS weights {path} unusable ({error}); LPIPS reported as unavailable", stacklevel=2)
        return None
    x = _to_bchw("pred", pred).detach().float()
    y = _to_bchw("target", target).detach().to(x.device, torch.float32)
    model = model.to(x.device)  # on the images' device: a CUDA run must not evaluate AlexNet on the CPU
    if x.shape != y.shape or x.shape[1] != 3:
        raise ValueError(f"pred {tuple(x.shape)} and target {tuple(y.shape)} must be equal-shaped RGB images")
    with torch.no_grad():
        return float(model(x, y).mean())
