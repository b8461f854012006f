"""Kinect-like artefacts for the synthetic room's depth and trajectory, so that floaters really appear.

A structured-light RGB-D camera (Kinect v1, the sensor of TUM RGB-D and ScanNet) differs from a perfect
depth image in four ways this model reproduces, each seeded per frame:

- **Flying pixels** along depth edges: a pixel whose footprint straddles a foreground and a background
  surface reads a depth between them. The floor(`edge_width_px`) pixels (at 320 pixels of width, scaled
  with the image) on either side of a jump larger than `edge_jump_m` take, with
  `flying_pixel_probability`, a depth drawn uniformly between the nearest and farthest depth within that
  distance. Back-projected, these are
  points in free space or behind the foreground's silhouette: the seeds of floaters.
- **Holes**: `hole_blobs` discs of radius `hole_radius_fraction` x width per frame read 0 (invalid, as on
  dark or specular surfaces), and edge pixels on the far side of a jump read 0 with
  `edge_hole_probability` (the projector's shadow).
- **Depth noise growing with distance**: Gaussian, sigma(z) = `noise_base_m` + `noise_quadratic` x
  (z - 0.4 m)^2, the axial noise model Nguyen et al. (3DIMPVT 2012) fitted to a Kinect v1 (1.2 mm +
  1.9 mm / m^2).
- **Pose jitter**: each frame's camera is displaced from the smooth hand-held path by a random
  translation (`pose_jitter_m` standard deviation per axis) and rotation (`pose_jitter_deg` about a random
  axis), as hand shake between frames. The stored ground truth is the jittered pose (the true camera), so
  tracking meets less regular motion than the constant-velocity model expects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Widths in pixels are given at this image width and scaled with the image.
REFERENCE_WIDTH = 320


@dataclass(frozen=True)
class KinectNoise:
    """The artefacts' strengths (see the module docstring); `KinectNoise()` is the floater-prone default."""

    flying_pixel_probability: float = 0.6
    edge_jump_m: float = 0.08
    edge_width_px: float = 1.5
    edge_hole_probability: float = 0.3
    hole_blobs: int = 4
    hole_radius_fraction: float = 0.02
    noise_base_m: float = 0.0012
    noise_quadratic: float = 0.0019
    pose_jitter_m: float = 0.002
    pose_jitter_deg: float = 0.15

    def __post_init__(self) -> None:
        for name in ("flying_pixel_probability", "edge_hole_probability"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"KinectNoise.{name}: expected a probability in [0, 1], got {getattr(self, name)}")
        for name in ("edge_jump_m", "edge_width_px", "hole_radius_fraction", "noise_base_m", "noise_quadratic",
                     "pose_jitter_m", "pose_jitter_deg"):
            if getattr(self, name) < 0:
                raise ValueError(f"KinectNoise.{name}: must be >= 0, got {getattr(self, name)}")
        if self.hole_blobs < 0:
            raise ValueError(f"KinectNoise.hole_blobs: must be >= 0, got {self.hole_blobs}")


def _neighbourhood(depth: np.ndarray, reduce, radius: int = 1) -> np.ndarray:
    """`reduce` (np.minimum / np.maximum) of each pixel's valid (2 radius + 1)^2 neighbourhood (invalid = 0
    ignored)."""
    fill = np.inf if reduce is np.minimum else -np.inf
    padded = np.pad(np.where(depth > 0, depth, fill), radius, constant_values=fill)
    h, w = depth.shape
    out = np.full_like(depth, fill)
    for dy in range(2 * radius + 1):
        for dx in range(2 * radius + 1):
            out = reduce(out, padded[dy:dy + h, dx:dx + w])
    return np.where(np.isfinite(out), out, 0.0).astype(depth.dtype)


def depth_edges(depth: np.ndarray, jump_m: float, radius: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mask of the valid pixels within `radius` pixels of a jump above `jump_m`, nearest and farthest
    valid depth within `radius` of each pixel)."""
    near, far = _neighbourhood(depth, np.minimum, radius), _neighbourhood(depth, np.maximum, radius)
    return (far - near > jump_m) & (depth > 0), near, far


def corrupt_depth(depth: np.ndarray, noise: KinectNoise, rng: np.random.Generator) -> np.ndarray:
    """One frame's depth [H, W] (metres, 0 = invalid) with the model's flying pixels, holes and noise."""
    h, w = depth.shape
    # The band's half-width in pixels: at least the pixel on either side of the jump.
    radius = max(1, int(np.floor(noise.edge_width_px * w / REFERENCE_WIDTH)))
    band, near, far = depth_edges(depth, noise.edge_jump_m, radius)
    out = depth.astype(np.float32).copy()
    # Shadow holes on the far side of the edge, decided before the flying pixels move depths around.
    far_side = band & (depth > 0.5 * (near + far))
    shadow = far_side & (rng.random(depth.shape) < noise.edge_hole_probability)
    flying = band & ~shadow & (rng.random(depth.shape) < noise.flying_pixel_probability)
    mix = rng.uniform(0.15, 0.85, size=depth.shape).astype(np.float32)
    out[flying] = (near + mix * (far - near))[flying]
    valid = out > 0
    sigma = noise.noise_base_m + noise.noise_quadratic * (out - 0.4) ** 2
    out = np.where(valid, out + rng.normal(size=out.shape).astype(np.float32) * sigma, 0.0)
    out[shadow] = 0.0
    ys, xs = np.mgrid[0:h, 0:w]
    for _ in range(noise.hole_blobs):
        cy, cx = rng.uniform(0, h), rng.uniform(0, w)
        radius = noise.hole_radius_fraction * w * rng.uniform(0.5, 1.5)
        out[(ys - cy) ** 2 + (xs - cx) ** 2 < radius ** 2] = 0.0
    return np.maximum(out, 0.0).astype(np.float32)


def _rotation(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rodrigues' rotation by `angle_rad` about the unit `axis`."""
    x, y, z = axis
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + np.sin(angle_rad) * k + (1 - np.cos(angle_rad)) * (k @ k)


def jitter_poses(world_from_camera: np.ndarray, noise: KinectNoise, rng: np.random.Generator) -> np.ndarray:
    """[F, 4, 4] world_from_camera each displaced by the model's random translation and rotation (about
    the camera centre)."""
    out = world_from_camera.copy()
    for pose in out:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = np.deg2rad(noise.pose_jitter_deg) * rng.normal()
        pose[:3, :3] = _rotation(axis, angle) @ pose[:3, :3]
        pose[:3, 3] += rng.normal(size=3) * noise.pose_jitter_m
    return out
