"""The public entry point: wsplat.render."""

from __future__ import annotations

import threading
from dataclasses import dataclass

import torch

from .torch_bridge import RenderFunction, render_without_grad
from .types import RenderOutput
from .validation import (check_background, check_batched, check_clip_distances, check_counts, check_image_size,
                         check_intrinsics, check_poses, check_same_device, check_tensor, host_values)


_INTRINSICS_CACHE_SIZE = 8
_intrinsics_cache: dict[tuple, torch.Tensor] = {}
_cache_lock = threading.Lock()
"""Guards the caches' eviction (two threads may render at once)."""
_zero_backgrounds: dict[tuple[str, int], torch.Tensor] = {}
_intrinsics_columns: dict[torch.device, torch.Tensor] = {}
_PACKED_ENTRIES = (0, 4, 2, 5)
"""fx, fy, cx, cy: their places in a flattened 3 x 3 K (the CUDA gather)."""


def _packed_intrinsics(K_given: torch.Tensor, num_cameras: int, batched: bool) -> torch.Tensor:
    """[num_cameras, 4] (fx, fy, cx, cy) of the caller's K ([3, 3] or [C, 3, 3]), its values checked.

    On the CPU the packed tensor is cached by K's values, not by the tensor (its id and version): a K
    changed in place through the numpy array behind it or through `K.data` keeps its version counter,
    and must not render with the old values. A SLAM loop passes one K thousands of times, so its values are checked
    and packed once. A CUDA K is not read back (that would wait for its stream on every render): it is
    packed on the device by one gather per render, so any change is seen, in stream order, and its
    values are not checked."""
    values = host_values(K_given)
    if values is None:
        return _gathered_intrinsics(K_given, num_cameras)
    cameras = values if K_given.dim() == 3 else [values]
    key = (tuple(v for k in cameras for row in k for v in row), len(cameras), num_cameras)
    intrinsics = _intrinsics_cache.get(key)
    if intrinsics is not None:
        return intrinsics
    check_intrinsics(cameras, batched)
    packed = torch.tensor([[k[0][0], k[1][1], k[0][2], k[1][2]] for k in cameras], dtype=torch.float32)
    intrinsics = packed if packed.shape[0] == num_cameras else packed.expand(num_cameras, 4).contiguous()
    with _cache_lock:
        if len(_intrinsics_cache) >= _INTRINSICS_CACHE_SIZE:
            _intrinsics_cache.pop(next(iter(_intrinsics_cache)))
        _intrinsics_cache[key] = intrinsics
    return intrinsics


def _gathered_intrinsics(K_given: torch.Tensor, num_cameras: int) -> torch.Tensor:
    """[num_cameras, 4] (fx, fy, cx, cy) of K ([3, 3] or [C, 3, 3]) gathered on its device: one small
    kernel, no host read (a GPU K's packing)."""
    flat = K_given.detach().reshape(-1, 9)
    columns = _intrinsics_columns.get(flat.device)
    if columns is None:
        columns = _intrinsics_columns[flat.device] = torch.tensor(_PACKED_ENTRIES, device=flat.device)
    packed = flat.index_select(1, columns)
    return packed if packed.shape[0] == num_cameras else packed.expand(num_cameras, 4).contiguous()


def _full_background(background: torch.Tensor | None, num_channels: int, device: torch.device) -> torch.Tensor:
    """[num_channels] values behind the splats: `background` for the colours (black when None), zero for
    the features. The all-zero one is made once per device and width (the renderer only reads it)."""
    key = (str(device), num_channels)
    zeros = _zero_backgrounds.get(key)
    if zeros is None:
        zeros = _zero_backgrounds[key] = torch.zeros(num_channels, dtype=torch.float32, device=device)
    if background is None:
        return zeros
    return torch.cat([background, zeros[3:]])


@dataclass(frozen=True)
class CheckedGeometry:
    """The checked geometric inputs shared by render and visibility: cameras batched to [C, ...]."""

    means: torch.Tensor
    opacities: torch.Tensor
    radii: torch.Tensor | None
    scales: torch.Tensor | None
    quats: torch.Tensor | None
    camera_from_world: torch.Tensor
    intrinsics: torch.Tensor
    """[C, 4] (fx, fy, cx, cy) of K, checked (see _packed_intrinsics)."""
    width: int
    height: int
    near: float
    far: float
    batched: bool
    device: torch.device


def check_geometry(means, opacities, camera_from_world, K, width, height, radii, scales, quats, near, far) -> CheckedGeometry:
    """Checks the Gaussians' geometry, the cameras and the image size (ValueError naming the argument)."""
    means = check_tensor("means", means, (None, 3))
    n = means.shape[0]
    opacities = check_tensor("opacities", opacities, (n,))
    camera_from_world, batched = check_batched("camera_from_world", camera_from_world, (4, 4))
    K_given = K
    K, k_batched = check_batched("K", K, (3, 3))
    num_cameras = camera_from_world.shape[0]
    if K.shape[0] != num_cameras and not (K.shape[0] == 1 and not k_batched):
        raise ValueError(f"K has {K.shape[0]} cameras but camera_from_world has {num_cameras}")
    width, height = check_image_size(width, height)
    if radii is not None and (scales is not None or quats is not None):
        raise ValueError("give either radii or (scales and quats), not both")
    if radii is None and (scales is None or quats is None):
        raise ValueError("give radii (isotropic), or both scales and quats (anisotropic)")
    if radii is not None:
        radii = check_tensor("radii", radii, (n,))
    else:
        scales = check_tensor("scales", scales, (n, 3))
        quats = check_tensor("quats", quats, (n, 4))
    near, far = check_clip_distances(near, far)
    device = check_same_device(dict(means=means, opacities=opacities, camera_from_world=camera_from_world, K=K,
                                    radii=radii, scales=scales, quats=quats))
    check_counts(num_cameras, n, width, height)
    check_poses(camera_from_world, batched)
    intrinsics = _packed_intrinsics(K_given, num_cameras, k_batched)
    return CheckedGeometry(means, opacities, radii, scales, quats, camera_from_world, intrinsics, width, height, near,
                           far, batched, device)


def render(
    means: torch.Tensor,
    opacities: torch.Tensor,
    colors: torch.Tensor,
    camera_from_world: torch.Tensor,
    K: torch.Tensor,
    width: int,
    height: int,
    *,
    radii: torch.Tensor | None = None,
    scales: torch.Tensor | None = None,
    quats: torch.Tensor | None = None,
    features: torch.Tensor | None = None,
    background: torch.Tensor | None = None,
    near: float = 0.01,
    far: float = 1e4,
) -> RenderOutput:
    """Renders 3D Gaussians into one or several pinhole cameras, differentiably.

    Colour, depth, silhouette and features are composited front to back in one pass (see
    docs/wsplat.md for the exact rules). Gradients flow to means, radii or scales and quats,
    opacities, colors, features and camera_from_world. All tensors are float32 on one device.

    Args:
        means: [N, 3] Gaussian centres, world frame, metres.
        opacities: [N] opacities in [0, 1].
        colors: [N, 3] colours (any range; composited linearly).
        camera_from_world: [4, 4] or [C, 4, 4] world-to-camera transforms, OpenCV axes
            (x right, y down, z forward); p_camera = camera_from_world @ p_world.
        K: [3, 3] or [C, 3, 3] pinhole intrinsics in pixels, zero skew; pixel (u, v) is centred at (u, v).
        width: Image width in pixels.
        height: Image height in pixels.
        radii: [N] isotropic standard deviations, metres. Exactly one of `radii` or (`scales`, `quats`).
        scales: [N, 3] standard deviations along the Gaussian's axes, metres.
        quats: [N, 4] wxyz rotations of the Gaussian's axes; need not be normalised.
        features: [N, D] extra channels (D >= 1) composited like colours, e.g. semantic codes.
        background: [3] colour behind the splats; black when None. Features have a zero background.
        near: Gaussians with camera z <= near (metres) are not drawn.
        far: Gaussians with camera z >= far (metres) are not drawn.

    Returns:
        RenderOutput with color [H, W, 3], depth [H, W] (sum of w_i z_i, not normalised), alpha [H, W],
        features [H, W, D] or None, visibility [N] and radii_px [N]; each with a leading [C] when
        camera_from_world is batched.

    Raises:
        ValueError: naming the argument, for a wrong type, dtype, shape, device or combination; a size past
            the renderer's limits (validation.MAX_PIXELS, MAX_PAIRS); and, for CPU tensors, a pose that is
            not rigid, a K that is not a finite pinhole matrix, or a non-finite background.
    """
    geometry = check_geometry(means, opacities, camera_from_world, K, width, height, radii, scales, quats, near, far)
    means, opacities, radii, scales, quats = geometry.means, geometry.opacities, geometry.radii, geometry.scales, geometry.quats
    camera_from_world, batched = geometry.camera_from_world, geometry.batched
    width, height, near, far = geometry.width, geometry.height, geometry.near, geometry.far
    n = means.shape[0]
    num_cameras = camera_from_world.shape[0]
    colors = check_tensor("colors", colors, (n, 3))
    if features is not None:
        features = check_tensor("features", features, (n, None))
        if features.shape[1] < 1:
            raise ValueError("features must have at least one channel, got shape [N, 0]")
    if background is not None:
        background = check_tensor("background", background, (3,))
    device = check_same_device(dict(means=means, colors=colors, features=features, background=background))
    if background is not None:
        check_background(background)

    channels = colors if features is None else torch.cat([colors, features], dim=1)
    num_channels = channels.shape[1]
    full_background = _full_background(background, num_channels, device)
    intrinsics = geometry.intrinsics

    def contiguous(t):
        return None if t is None else t.contiguous()

    arguments = (means.contiguous(), contiguous(radii), contiguous(scales), contiguous(quats), opacities.contiguous(),
                 channels.contiguous(), camera_from_world.contiguous(), intrinsics, full_background,
                 width, height, near, far)
    differentiable = torch.is_grad_enabled() and any(
        t is not None and t.requires_grad for t in (means, radii, scales, quats, opacities, channels, camera_from_world))
    # A render no gradient can be asked of (a viewer, an evaluation, `torch.no_grad()`) skips autograd and
    # keeps nothing for a backward.
    render_images = RenderFunction.apply if differentiable else render_without_grad
    flat_channels, depth, alpha, visibility, radii_px = render_images(*arguments)
    # Reshaped with views only: a view's backward is free, while a slice or an index ([0]) allocates
    # and zero-fills a full-size gradient in backward, several per render.
    cameras = (num_cameras,) if batched else ()
    image_shape = (*cameras, height, width)
    if features is None:
        color, feature_images = flat_channels.view(*image_shape, 3), None
    else:
        images = flat_channels.view(*image_shape, num_channels)
        color, feature_images = images[..., :3], images[..., 3:]
    return RenderOutput(
        color=color,
        depth=depth.view(image_shape),
        alpha=alpha.view(image_shape),
        features=feature_images,
        visibility=visibility.view(*cameras, n),
        radii_px=radii_px.view(*cameras, n),
    )
