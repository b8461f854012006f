"""Renders a small procedural scene to PNG with wsplat alone (no SLAM): colour, depth and silhouette.

    python examples/render_standalone.py --out render.png [--device cuda] [--width 320 --height 240]

A spiral of anisotropic Gaussians around a sphere of isotropic ones, seen from a camera 3 m away.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import torch

import wsplat


def spiral_scene(n: int, device: torch.device) -> dict[str, torch.Tensor]:
    """n Gaussians: half on a unit sphere (isotropic), half on a spiral (elongated along it)."""
    gen = torch.Generator().manual_seed(0)
    half = n // 2
    direction = torch.nn.functional.normalize(torch.randn(half, 3, generator=gen), dim=1)
    t = torch.linspace(0, 6 * math.pi, n - half)
    spiral = torch.stack([1.6 * torch.cos(t), 0.25 * t - 2.3, 1.6 * torch.sin(t)], 1)
    means = torch.cat([direction, spiral])
    colors = torch.cat([0.5 + 0.5 * direction, torch.stack([0.9 + 0 * t, 0.5 + 0.4 * torch.sin(t), 0.2 + 0 * t], 1)])
    # Sphere Gaussians: tiny ellipsoids flattened along the normal; spiral: elongated along the tangent.
    scales = torch.cat([torch.tensor([[0.04, 0.04, 0.008]]).expand(half, 3), torch.tensor([[0.09, 0.02, 0.02]]).expand(n - half, 3)])
    normal_rot = _quat_from_z_to(direction)
    tangent = torch.nn.functional.normalize(torch.stack([-torch.sin(t), 0.25 / 1.6 + 0 * t, torch.cos(t)], 1), dim=1)
    spiral_rot = _quat_from_x_to(tangent)
    return dict(means=means, colors=colors.clamp(0, 1), opacities=torch.full((n,), 0.9), scales=scales,
                quats=torch.cat([normal_rot, spiral_rot]))


def _quat_from_z_to(v: torch.Tensor) -> torch.Tensor:
    """wxyz quaternions rotating +z onto each unit vector v [N, 3]."""
    z = torch.tensor([0.0, 0.0, 1.0]).expand_as(v)
    return _quat_between(z, v)


def _quat_from_x_to(v: torch.Tensor) -> torch.Tensor:
    x = torch.tensor([1.0, 0.0, 0.0]).expand_as(v)
    return _quat_between(x, v)


def _quat_between(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """wxyz quaternions of the shortest rotation taking unit vectors a onto b (both [N, 3])."""
    w = 1.0 + (a * b).sum(1, keepdim=True)
    q = torch.cat([w, torch.cross(a, b, dim=1)], 1)
    return torch.nn.functional.normalize(q + torch.tensor([0.0, 1e-6, 0.0, 0.0]), dim=1)


def look_at(eye, target, up=(0.0, -1.0, 0.0)) -> torch.Tensor:
    """camera_from_world [4, 4] of a camera at `eye` looking at `target`, OpenCV axes (y down)."""
    eye, target, up = (torch.tensor(x, dtype=torch.float32) for x in (eye, target, up))
    forward = torch.nn.functional.normalize(target - eye, dim=0)
    right = torch.nn.functional.normalize(torch.cross(forward, up, dim=0), dim=0)
    down = torch.cross(forward, right, dim=0)
    rot = torch.stack([right, down, forward])
    view = torch.eye(4)
    view[:3, :3] = rot
    view[:3, 3] = -rot @ eye
    return view


def save_png(path: Path, image: np.ndarray) -> None:
    """Writes an [H, W, 3] float image in [0, 1] as an 8-bit PNG."""
    import cv2
    bgr = (np.clip(image, 0, 1) * 255 + 0.5).astype(np.uint8)[..., ::-1]
    if not cv2.imwrite(str(path), bgr):
        raise OSError(f"could not write {path}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("render.png"))
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--gaussians", type=int, default=20000)
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    scene = {k: v.to(device) for k, v in spiral_scene(args.gaussians, device).items()}
    f = 0.9 * args.width
    K = torch.tensor([[f, 0, (args.width - 1) / 2], [0, f, (args.height - 1) / 2], [0, 0, 1]], device=device)
    view = look_at((0.0, -1.4, -4.8), (0.0, 0.0, 0.0)).to(device)
    out = wsplat.render(scene["means"], scene["opacities"], scene["colors"], view, K, args.width, args.height,
                        scales=scene["scales"], quats=scene["quats"], background=torch.full((3,), 0.08, device=device))
    depth = (out.depth / out.alpha.clamp(min=1e-6)).cpu().numpy()
    valid = out.alpha.cpu().numpy() > 0.5
    near, far = (np.percentile(depth[valid], [2, 98]) if valid.any() else (0.0, 1.0))
    depth_vis = np.where(valid, 1 - np.clip((depth - near) / max(far - near, 1e-6), 0, 1), 0)
    panels = [out.color.cpu().numpy(), np.repeat(depth_vis[..., None], 3, 2), np.repeat(out.alpha.cpu().numpy()[..., None], 3, 2)]
    save_png(args.out, np.concatenate(panels, axis=1))
    print(f"wrote {args.out}: colour | depth (near = bright) | silhouette, {int((out.radii_px > 0).sum())} of "
          f"{args.gaussians} Gaussians on screen")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
