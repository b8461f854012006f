"""The virtual cameras of VCVP: the keyframe's camera orbited by +-theta about its focal point.

The focal point (the pivot) is the point on the optical axis at the keyframe's median valid depth. A
virtual camera is the real one rotated about an axis through the pivot: about the camera's vertical (y)
axis for VC1 / VC2 (a swing in the horizontal xz plane), about its horizontal (x) axis for VC3 / VC4 (a
swing in the vertical yz plane). Rotating the whole camera frame about the pivot keeps the pivot on the
optical axis at the same distance, so each virtual camera still looks at it.

Frames: camera_from_world [.., 4, 4] with OpenCV axes (x right, y down, z forward), metres.
"""

from __future__ import annotations

import math

import torch

from neds_slam.configs import VirtualViews

#: Camera axis index and sign of each virtual camera, VC1..VC4: y is the vertical axis, x the horizontal.
VIRTUAL_CAMERAS = {"VC1": (1, 1.0), "VC2": (1, -1.0), "VC3": (0, 1.0), "VC4": (0, -1.0)}
CONFIGURATIONS = {VirtualViews.A: ("VC1", "VC2"), VirtualViews.B: ("VC3", "VC4"),
                  VirtualViews.C: ("VC1", "VC2", "VC3", "VC4")}

#: Every this-many-th pixel (both axes) enters the focal depth's median: robust, and ~16x less work.
FOCAL_DEPTH_STRIDE = 4


def focal_depth_m(depth: torch.Tensor) -> torch.Tensor:
    """The median valid depth of one depth image [H, W] (metres, 0 = invalid), as a 0-d tensor on its
    device (no host read: nanmedian over the invalid pixels made NaN, not a boolean selection); 1 m when
    no pixel is valid."""
    sample = depth[::FOCAL_DEPTH_STRIDE, ::FOCAL_DEPTH_STRIDE].reshape(-1)
    median = torch.nanmedian(torch.where(sample > 0, sample, torch.full_like(sample, float("nan"))))
    return torch.where(torch.isnan(median), torch.ones_like(median), median)


def axis_rotation(axis: int, angle_rad: float, *, dtype=torch.float32, device=None) -> torch.Tensor:
    """[3, 3] right-handed rotation by `angle_rad` about coordinate axis `axis` (0 = x, 1 = y, 2 = z)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    rotation = torch.eye(3, dtype=dtype, device=device)
    rotation[i, i], rotation[i, j], rotation[j, i], rotation[j, j] = c, -s, s, c
    return rotation


def orbit_about_focal_point(camera_from_world: torch.Tensor, focal_depth: torch.Tensor, axis: int,
                            angle_rad: float) -> torch.Tensor:
    """The camera rotated by `angle_rad` about its own `axis` through the point at `focal_depth` on its
    optical axis.

    With the pivot p = (0, 0, d) in camera coordinates and R the rotation, world_from_virtual =
    world_from_camera T(p) R T(-p), hence virtual_from_world = T(p) R^T T(-p) camera_from_world.

    Args:
        camera_from_world: [..., 4, 4].
        focal_depth: [...] metres (broadcast against the poses' batch shape).
        axis: 0 (x, horizontal) or 1 (y, vertical) of the camera.
        angle_rad: signed angle, radians.

    Returns:
        [..., 4, 4] the virtual cameras' camera_from_world.
    """
    rotation = axis_rotation(axis, angle_rad, dtype=camera_from_world.dtype, device=camera_from_world.device)
    batch = camera_from_world.shape[:-2]
    pivot = torch.zeros((*batch, 3), dtype=camera_from_world.dtype, device=camera_from_world.device)
    pivot[..., 2] = torch.as_tensor(focal_depth, dtype=camera_from_world.dtype, device=camera_from_world.device)
    motion = torch.zeros((*batch, 4, 4), dtype=camera_from_world.dtype, device=camera_from_world.device)
    motion[..., :3, :3] = rotation.T
    motion[..., :3, 3] = pivot - pivot @ rotation  # p - R^T p, as row vectors
    motion[..., 3, 3] = 1.0
    return motion @ camera_from_world


def virtual_cameras(camera_from_world: torch.Tensor, focal_depth: torch.Tensor, theta_deg: float,
                    views: VirtualViews) -> torch.Tensor:
    """The configuration's virtual cameras of each keyframe.

    Args:
        camera_from_world: [F, 4, 4] the keyframes' poses.
        focal_depth: [F] their focal depths, metres.
        theta_deg: orbit angle, degrees.
        views: configuration A (VC1, VC2), B (VC3, VC4) or C (all four), in that order.

    Returns:
        [F, V, 4, 4] camera_from_world of the virtual cameras.
    """
    names = CONFIGURATIONS[views]
    theta = math.radians(theta_deg)
    return torch.stack([orbit_about_focal_point(camera_from_world, focal_depth, VIRTUAL_CAMERAS[name][0],
                                                VIRTUAL_CAMERAS[name][1] * theta) for name in names], dim=1)
