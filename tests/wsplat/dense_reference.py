"""An independent dense pure-torch renderer: every Gaussian at every pixel, same rules as wsplat.

Written straight from the rules in docs/wsplat.md with plain tensor algebra (no tiles, no sorting
kernels, no hand-written gradients), so that autograd through it is the reference for wsplat's
gradients. Memory is O(C * N * H * W): tiny scenes only. Works in float32 or float64.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

ALPHA_MIN = 1.0 / 255.0
ALPHA_MAX = 0.99
S_CUTOFF = 4.5
T_MIN = 1e-4
BLUR_PX2 = 0.3
FOV_MARGIN = 0.3
TILE = 16


@dataclass
class DenseOutput:
    color: torch.Tensor
    depth: torch.Tensor
    alpha: torch.Tensor
    features: torch.Tensor | None
    visibility: torch.Tensor
    radii_px: torch.Tensor


def rotation_from_wxyz(q: torch.Tensor) -> torch.Tensor:
    """[N, 4] wxyz (any norm) -> [N, 3, 3]."""
    q = q / q.norm(dim=-1, keepdim=True)
    w, x, y, z = q.unbind(-1)
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    ], dim=-1).reshape(-1, 3, 3)


def _project_one_camera(means, cov_world, view, K, width, height):
    """Pixel means [N, 2], 2D covariances [N, 2, 2] and camera points [N, 3] for one camera."""
    rot, t = view[:3, :3], view[:3, 3]
    p = means @ rot.T + t
    cov_cam = rot @ cov_world @ rot.T
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    x, y, z = p.unbind(-1)
    mx = FOV_MARGIN * width / (2 * fx)
    my = FOV_MARGIN * height / (2 * fy)
    u = torch.clamp(x / z, min=-(cx / fx + mx), max=(width - cx) / fx + mx)
    v = torch.clamp(y / z, min=-(cy / fy + my), max=(height - cy) / fy + my)
    zeros = torch.zeros_like(z)
    jac = torch.stack([
        torch.stack([fx / z, zeros, -fx * u / z], -1),
        torch.stack([zeros, fy / z, -fy * v / z], -1),
    ], dim=-2)
    cov2d = jac @ cov_cam @ jac.transpose(-1, -2)
    cov2d = cov2d + BLUR_PX2 * torch.eye(2, dtype=means.dtype, device=means.device)
    mean2d = torch.stack([fx * x / z + cx, fy * y / z + cy], -1)
    return mean2d, cov2d, p


def _touches_any_tile(mean2d, conic, cutoff, width, height):
    """Whether each ellipse s <= cutoff reaches some tile's pixel-centre rectangle (brute force, [N])."""
    hits = torch.zeros(mean2d.shape[0], dtype=torch.bool, device=mean2d.device)
    a, b, c = conic[:, 0, 0], conic[:, 0, 1], conic[:, 1, 1]
    for y0 in range(0, height, TILE):
        for x0 in range(0, width, TILE):
            x1, y1 = min(x0 + TILE - 1, width - 1), min(y0 + TILE - 1, height - 1)
            # Minimum of s over the rectangle by dense sampling of its boundary and the clamped mean.
            px = torch.clamp(mean2d[:, 0], x0, x1)
            py = torch.clamp(mean2d[:, 1], y0, y1)
            best = 0.5 * (a * (px - mean2d[:, 0]) ** 2 + c * (py - mean2d[:, 1]) ** 2) + b * (px - mean2d[:, 0]) * (py - mean2d[:, 1])
            ts = torch.linspace(0, 1, 257, dtype=mean2d.dtype, device=mean2d.device)
            edges = [(x0 + 0 * ts, y0 + (y1 - y0) * ts), (x1 + 0 * ts, y0 + (y1 - y0) * ts),
                     (x0 + (x1 - x0) * ts, y0 + 0 * ts), (x0 + (x1 - x0) * ts, y1 + 0 * ts)]
            for ex, ey in edges:
                dx = ex[None] - mean2d[:, :1]
                dy = ey[None] - mean2d[:, 1:]
                s = 0.5 * (a[:, None] * dx * dx + c[:, None] * dy * dy) + b[:, None] * dx * dy
                best = torch.minimum(best, s.min(dim=1).values)
            hits |= best <= cutoff * (1 + 1e-3)
    return hits


def render_dense(means, opacities, colors, camera_from_world, K, width, height, *, radii=None, scales=None,
                 quats=None, features=None, background=None, near=0.01, far=1e4) -> DenseOutput:
    """Same arguments and outputs as wsplat.render, computed densely."""
    batched = camera_from_world.dim() == 3
    views = camera_from_world if batched else camera_from_world[None]
    Ks = K if K.dim() == 3 else K[None].expand(views.shape[0], 3, 3)
    dtype, device = means.dtype, means.device
    n = means.shape[0]
    if radii is not None:
        cov_world = (radii ** 2)[:, None, None] * torch.eye(3, dtype=dtype, device=device)
        finite = torch.isfinite(radii)
    else:
        rq = rotation_from_wxyz(quats) @ torch.diag_embed(scales)
        cov_world = rq @ rq.transpose(-1, -2)
        finite = torch.isfinite(scales).all(-1) & torch.isfinite(quats).all(-1)
    channels = colors if features is None else torch.cat([colors, features], 1)
    finite = finite & torch.isfinite(means).all(-1) & torch.isfinite(opacities) & torch.isfinite(channels).all(-1)
    safe = lambda t: torch.where(finite.reshape(-1, *([1] * (t.dim() - 1))), t, torch.ones_like(t))  # noqa: E731
    means_s, cov_s, opac_s, chan_s = safe(means), safe(cov_world), safe(opacities), safe(channels)
    bg = torch.zeros(channels.shape[1], dtype=dtype, device=device)
    if background is not None:
        bg = torch.cat([background, bg[3:]])
    ys, xs = torch.meshgrid(torch.arange(height, dtype=dtype, device=device),
                            torch.arange(width, dtype=dtype, device=device), indexing="ij")
    outs = []
    for view, Kc in zip(views, Ks):
        mean2d, cov2d, p = _project_one_camera(means_s, cov_s, view, Kc, width, height)
        z = p[:, 2]
        det = cov2d[:, 0, 0] * cov2d[:, 1, 1] - cov2d[:, 0, 1] ** 2
        conic = torch.linalg.inv(cov2d)
        cutoff = torch.clamp(torch.log(opac_s / ALPHA_MIN), max=S_CUTOFF)
        valid = finite & (z > near) & (z < far) & (det > 0) & (cutoff > 0)
        with torch.no_grad():
            valid = valid & _touches_any_tile(mean2d.detach(), conic.detach(), cutoff.detach(), width, height)
            ext = torch.sqrt(2 * cutoff[:, None] * torch.stack([cov2d[:, 0, 0], cov2d[:, 1, 1]], -1))
            radii_px = torch.where(valid, torch.ceil(ext.max(-1).values), torch.zeros_like(z)).to(torch.int32)
        order = torch.argsort(torch.where(valid, z, torch.full_like(z, math.inf)), stable=True)
        dx = xs[None] - mean2d[order, 0, None, None]
        dy = ys[None] - mean2d[order, 1, None, None]
        con = conic[order]
        s = 0.5 * (con[:, 0, 0, None, None] * dx ** 2 + con[:, 1, 1, None, None] * dy ** 2) + con[:, 0, 1, None, None] * dx * dy
        alpha = torch.clamp(opac_s[order, None, None] * torch.exp(-s), max=ALPHA_MAX)
        reach = valid[order, None, None] & (s <= S_CUTOFF) & (alpha >= ALPHA_MIN)
        alpha = torch.where(reach, alpha, torch.zeros_like(alpha))
        t_after = torch.cumprod(1 - alpha, dim=0)
        included = (t_after >= T_MIN).to(dtype)  # monotone, so this is exactly the prefix before the stop
        alpha = alpha * included
        t_before = torch.cumprod(torch.cat([torch.ones_like(alpha[:1]), 1 - alpha[:-1]]), dim=0)
        w = alpha * t_before
        t_final = torch.prod(1 - alpha, dim=0)
        chans = torch.einsum("nhw,nc->hwc", w, chan_s[order]) + t_final[..., None] * bg
        depth = torch.einsum("nhw,n->hw", w, z[order])
        vis = torch.zeros(n, dtype=dtype, device=device)
        vis[order] = w.detach().amax(dim=(1, 2)) if n > 0 else vis
        outs.append((chans, depth, 1 - t_final, vis, radii_px))
    chans, depth, alpha, vis, radii_px = (torch.stack(x) for x in zip(*outs))
    out = DenseOutput(chans[..., :3], depth, alpha, chans[..., 3:] if features is not None else None, vis, radii_px)
    if not batched:
        out = DenseOutput(out.color[0], out.depth[0], out.alpha[0], None if out.features is None else out.features[0],
                          out.visibility[0], out.radii_px[0])
    return out


def count_touched_tiles(means, opacities, colors, camera_from_world, K, width, height, *, radii=None, scales=None,
                        quats=None, features=None, background=None, near=0.01, far=1e4) -> int:
    """Brute-force number of (Gaussian, tile) pairs whose 3-sigma, alpha >= 1/255 ellipse touches the tile.

    Samples each tile's pixel-centre rectangle densely instead of solving for the closest point.
    """
    if radii is not None:
        cov_world = (radii ** 2)[:, None, None] * torch.eye(3)
    else:
        rq = rotation_from_wxyz(quats) @ torch.diag_embed(scales)
        cov_world = rq @ rq.transpose(-1, -2)
    mean2d, cov2d, p = _project_one_camera(means, cov_world, camera_from_world, K, width, height)
    conic = torch.linalg.inv(cov2d)
    cutoff = torch.clamp(torch.log(opacities / ALPHA_MIN), max=S_CUTOFF)
    valid = (p[:, 2] > near) & (p[:, 2] < far) & (cutoff > 0)
    total = 0
    for y0 in range(0, height, TILE):
        for x0 in range(0, width, TILE):
            x1, y1 = min(x0 + TILE - 1, width - 1), min(y0 + TILE - 1, height - 1)
            ys, xs = torch.meshgrid(torch.linspace(y0, y1, 64), torch.linspace(x0, x1, 64), indexing="ij")
            dx = xs.reshape(1, -1) - mean2d[:, :1]
            dy = ys.reshape(1, -1) - mean2d[:, 1:]
            s = 0.5 * (conic[:, 0, 0, None] * dx ** 2 + conic[:, 1, 1, None] * dy ** 2) + conic[:, 0, 1, None] * dx * dy
            # Dense sampling can miss a sliver: also count the mean's clamp into the rectangle.
            cx = torch.clamp(mean2d[:, 0], x0, x1) - mean2d[:, 0]
            cy = torch.clamp(mean2d[:, 1], y0, y1) - mean2d[:, 1]
            s_clamp = 0.5 * (conic[:, 0, 0] * cx ** 2 + conic[:, 1, 1] * cy ** 2) + conic[:, 0, 1] * cx * cy
            best = torch.minimum(s.min(dim=1).values, s_clamp)
            total += int(((best <= cutoff) & valid).sum())
    return total
