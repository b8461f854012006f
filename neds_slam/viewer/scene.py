"""What the viewer draws, as plain arrays: splats, camera poses, colourings and image panels.

Nothing here imports viser, so the conversions are tested without it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from neds_slam.export.splats import GaussianSplats
from neds_slam.common.poses import quat_to_rotmat, rotmat_to_quat
from neds_slam.semantics.palette import palette


#: The unit vector of each world-up name the exports and the viewer use.
UP_VECTORS = {"+x": (1.0, 0.0, 0.0), "-x": (-1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0), "-y": (0.0, -1.0, 0.0),
              "+z": (0.0, 0.0, 1.0), "-z": (0.0, 0.0, -1.0)}


@dataclass(frozen=True)
class SplatArrays:
    """N Gaussians as a browser splat renderer takes them (float32 numpy, world frame, metres).

    Attributes:
        centers: [N, 3].
        covariances: [N, 3, 3] R diag(s^2) R^T.
        rgbs: [N, 3] in [0, 1].
        opacities: [N, 1] in [0, 1].
    """

    centers: np.ndarray
    covariances: np.ndarray
    rgbs: np.ndarray
    opacities: np.ndarray

    @property
    def count(self) -> int:
        return int(self.centers.shape[0])


def splat_arrays(splats: GaussianSplats, *, max_count: int | None = None, rgbs: np.ndarray | None = None,
                 seed: int = 0) -> tuple[SplatArrays, np.ndarray]:
    """The splats as arrays for drawing, and the indices [M] of the Gaussians kept.

    Args:
        splats: the map.
        max_count: keep at most this many (a seeded random subset, so a large map stays responsive in the
            browser); None keeps all.
        rgbs: [N, 3] colours to draw instead of the map's (depth or class colourings), in [0, 1].
        seed: seed of the subset.
    """
    n = splats.num_gaussians
    keep = np.arange(n)
    if max_count is not None and n > max_count:
        keep = np.sort(np.random.default_rng(seed).choice(n, size=max_count, replace=False))
    index = torch.from_numpy(keep).to(splats.device)
    with torch.no_grad():
        scales = splats.scales[index].double()
        rotation = quat_to_rotmat(splats.unit_quats[index].double())
        covariances = rotation @ torch.diag_embed(scales.square()) @ rotation.transpose(-1, -2)
        colors = splats.colors[index].clamp(0.0, 1.0)
        opacities = splats.opacities[index]
        centers = splats.means[index]
    drawn = colors.cpu().numpy() if rgbs is None else np.asarray(rgbs, dtype=np.float32)[keep]
    return SplatArrays(centers.cpu().numpy().astype(np.float32), covariances.cpu().numpy().astype(np.float32),
                       np.ascontiguousarray(drawn, dtype=np.float32),
                       opacities.cpu().numpy().astype(np.float32)[:, None]), keep


@dataclass(frozen=True)
class CameraPose:
    """A camera as the viewer places it: world_from_camera as (wxyz, position), OpenCV axes (x right, y down,
    z forward), and its vertical field of view and aspect for a frustum."""

    wxyz: np.ndarray
    position: np.ndarray
    fov_y_rad: float
    aspect: float


def camera_pose(world_from_camera: np.ndarray, K: np.ndarray, width: int, height: int) -> CameraPose:
    """The pose [4, 4] (world_from_camera) and pinhole K [3, 3] of a width x height camera as a CameraPose."""
    pose = torch.as_tensor(np.asarray(world_from_camera, dtype=np.float64))
    wxyz = rotmat_to_quat(pose[:3, :3]).numpy()
    fov_y = 2.0 * float(np.arctan2(height / 2.0, float(K[1][1])))
    return CameraPose(wxyz, pose[:3, 3].numpy().copy(), fov_y, width / height)


def depth_colors(points: np.ndarray, camera_from_world: np.ndarray) -> np.ndarray:
    """[N, 3] colours in [0, 1] of points [N, 3] by their depth (camera z) in one camera: near blue, far
    yellow (viridis-like ramp over the 2nd-98th percentile), points behind the camera grey."""
    z = points @ np.asarray(camera_from_world)[:3, :3].T[:, 2] + np.asarray(camera_from_world)[2, 3]
    ahead = z > 0
    colors = np.full((len(points), 3), 0.5, dtype=np.float32)
    if ahead.any():
        lo, hi = np.percentile(z[ahead], [2, 98])
        t = np.clip((z[ahead] - lo) / max(hi - lo, 1e-6), 0.0, 1.0)[:, None]
        near, mid, far = np.array([0.27, 0.0, 0.33]), np.array([0.13, 0.57, 0.55]), np.array([0.99, 0.91, 0.14])
        colors[ahead] = np.where(t < 0.5, near + (mid - near) * (2 * t), mid + (far - mid) * (2 * t - 1))
    return colors


def class_colors(labels: np.ndarray, num_classes: int) -> np.ndarray:
    """[N, 3] colours in [0, 1] of class ids [N] in the run's label palette (the render grid's)."""
    table = palette(max(num_classes, int(labels.max(initial=0)) + 1))
    return table[np.clip(labels, 0, len(table) - 1)]


def class_legend(class_names: dict[int, str], present: np.ndarray, num_classes: int) -> str:
    """Markdown of the classes present [ids], each as a coloured square and its name."""
    table = class_colors(np.arange(num_classes), num_classes)
    rows = []
    for class_id in sorted(set(int(c) for c in present)):
        r, g, b = (np.clip(table[class_id], 0, 1) * 255).astype(int)
        name = class_names.get(class_id, f"class {class_id}")
        rows.append(f"<span style='color:rgb({r},{g},{b})'>&#9632;</span> {class_id}: {name}")
    return "<br>".join(rows) if rows else "(no classes)"


def side_by_side(measured: np.ndarray, rendered: np.ndarray, max_width: int = 960) -> np.ndarray:
    """uint8 [h, 2w, 3]: the measured frame and its render (float [H, W, 3] in [0, 1]) next to each other,
    every k-th pixel so that 2w <= max_width (a panel needs no more, and a 1200 x 680 pair would cost the
    loop a 2400-pixel-wide JPEG every update)."""
    step = max(1, -(-2 * measured.shape[1] // max_width))
    pair = np.concatenate([np.clip(measured[::step, ::step], 0, 1), np.clip(rendered[::step, ::step], 0, 1)], axis=1)
    return (pair * 255.0 + 0.5).astype(np.uint8)


def overview_camera(centres: np.ndarray, world_up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) of a camera that sees points [N, 3] (world, metres): aimed at their median, from
    above and behind by their extent, so a page opens on the whole map."""
    look_at = np.median(centres, axis=0)
    extent = float(np.percentile(np.linalg.norm(centres - look_at, axis=1), 90)) if len(centres) else 1.0
    up = np.asarray(world_up, dtype=np.float64)
    side = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    side /= np.linalg.norm(side)
    return look_at + (1.2 * side + 0.8 * up) * max(extent, 0.1) * 1.5, look_at
