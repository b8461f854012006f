"""Camera poses: unit quaternion (wxyz) + translation <-> camera_from_world, rigid inverses, motion model,
and the one look-at construction (`world_from_camera_looking_at`, `look_at`).

`camera_from_world` is [..., 4, 4] with column vectors: p_camera = camera_from_world @ p_world, OpenCV axes.
"""

from __future__ import annotations

import numpy as np
import torch


def _check_last(name: str, tensor: torch.Tensor, shape: tuple[int, ...]) -> None:
    if tuple(tensor.shape[tensor.dim() - len(shape):]) != shape or tensor.dim() < len(shape):
        raise ValueError(f"{name}: expected shape [..., {', '.join(map(str, shape))}], got {list(tensor.shape)}")


def _quadratic_rotation_basis(dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """C [9, 16] with R(q) = C @ vec(q q^T) / |q|^2 for wxyz quaternions: R is a quadratic form in q."""
    key = (dtype, device)
    if key not in _ROTATION_BASIS:
        w, x, y, z = range(4)
        terms = {  # entry of R -> ((a, b, coefficient), ...) over q_a q_b
            0: ((w, w, 1), (x, x, 1), (y, y, -1), (z, z, -1)), 1: ((x, y, 2), (w, z, -2)), 2: ((x, z, 2), (w, y, 2)),
            3: ((x, y, 2), (w, z, 2)), 4: ((w, w, 1), (x, x, -1), (y, y, 1), (z, z, -1)), 5: ((y, z, 2), (w, x, -2)),
            6: ((x, z, 2), (w, y, -2)), 7: ((y, z, 2), (w, x, 2)), 8: ((w, w, 1), (x, x, -1), (y, y, -1), (z, z, 1)),
        }
        basis = torch.zeros(9, 4, 4, dtype=torch.float64)
        for entry, products in terms.items():
            for a, b, coefficient in products:
                basis[entry, a, b] += coefficient / 2
                basis[entry, b, a] += coefficient / 2
        _ROTATION_BASIS[key] = basis.reshape(9, 16).to(dtype=dtype, device=device)
    return _ROTATION_BASIS[key]


_ROTATION_BASIS: dict = {}


def quat_to_rotmat(quat_wxyz: torch.Tensor) -> torch.Tensor:
    """Rotation matrices [..., 3, 3] of quaternions [..., 4] (wxyz; normalised here, so any non-zero q works).

    Written as one constant quadratic form, R = C vec(q q^T) / |q|^2, rather than entry by entry: a handful
    of kernels instead of dozens, which is what a tracking iteration on the GPU waits for.
    """
    _check_last("quat_wxyz", quat_wxyz, (4,))
    q = quat_wxyz
    outer = (q[..., :, None] * q[..., None, :]).reshape(*q.shape[:-1], 16)
    basis = _quadratic_rotation_basis(q.dtype, q.device)
    rotation = (outer @ basis.T) / (q * q).sum(dim=-1, keepdim=True)
    return rotation.reshape(*q.shape[:-1], 3, 3)


def rotmat_to_quat(rotation: torch.Tensor) -> torch.Tensor:
    """Unit quaternions [..., 4] (wxyz, w >= 0) of rotation matrices [..., 3, 3]."""
    _check_last("rotation", rotation, (3, 3))
    m = rotation
    trace = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    # Four candidate formulas, each well conditioned where its pivot is large; take the best per matrix.
    candidates = torch.stack([
        torch.stack([1 + trace, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
        torch.stack([m[..., 2, 1] - m[..., 1, 2], 1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2], m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
        torch.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2], m[..., 1, 2] + m[..., 2, 1]], -1),
        torch.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], 1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2]], -1),
    ], dim=-2)
    pivots = torch.stack([1 + trace, 1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2],
                          1 - m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2], 1 - m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2]], -1)
    best = pivots.argmax(dim=-1)
    q = torch.gather(candidates, -2, best[..., None, None].expand(*best.shape, 1, 4)).squeeze(-2)
    q = q / q.norm(dim=-1, keepdim=True)
    return torch.where(q[..., :1] < 0, -q, q)


def pose_from_quat_translation(quat_wxyz: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """camera_from_world [..., 4, 4] from a rotation quaternion [..., 4] (wxyz) and a translation [..., 3] (m).

    Differentiable in both; the quaternion is normalised inside.
    """
    _check_last("translation", translation, (3,))
    rotation = quat_to_rotmat(quat_wxyz)
    top = torch.cat([rotation, translation[..., :, None]], dim=-1)
    bottom = torch.zeros((*top.shape[:-2], 1, 4), dtype=top.dtype, device=top.device)
    bottom[..., 0, 3] = 1.0
    return torch.cat([top, bottom], dim=-2)


def quat_translation_from_pose(camera_from_world: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(quaternion [..., 4] wxyz, translation [..., 3]) of camera_from_world [..., 4, 4]."""
    _check_last("camera_from_world", camera_from_world, (4, 4))
    return rotmat_to_quat(camera_from_world[..., :3, :3]), camera_from_world[..., :3, 3]


def invert_rigid(transform: torch.Tensor) -> torch.Tensor:
    """Inverse of rigid transforms [..., 4, 4] (e.g. world_from_camera from camera_from_world)."""
    _check_last("transform", transform, (4, 4))
    rotation_t = transform[..., :3, :3].transpose(-1, -2)
    inverse = torch.zeros_like(transform)
    inverse[..., :3, :3] = rotation_t
    inverse[..., :3, 3] = -(rotation_t @ transform[..., :3, 3:4])[..., 0]
    inverse[..., 3, 3] = 1.0
    return inverse


def rotation_angle_deg(a_from_b: torch.Tensor, c_from_b: torch.Tensor) -> torch.Tensor:
    """Angle in degrees [...] of the relative rotation between two poses [..., 4, 4] with the same source frame."""
    relative = a_from_b[..., :3, :3] @ c_from_b[..., :3, :3].transpose(-1, -2)
    cos = ((relative[..., 0, 0] + relative[..., 1, 1] + relative[..., 2, 2] - 1) / 2).clamp(-1.0, 1.0)
    return torch.rad2deg(torch.acos(cos))


def camera_distance_m(a_from_world: torch.Tensor, b_from_world: torch.Tensor) -> torch.Tensor:
    """Distance in metres [...] between the camera centres of two camera_from_world poses [..., 4, 4]."""
    centre_a = invert_rigid(a_from_world)[..., :3, 3]
    centre_b = invert_rigid(b_from_world)[..., :3, 3]
    return (centre_a - centre_b).norm(dim=-1)


def predict_constant_velocity(previous: torch.Tensor, before_previous: torch.Tensor | None) -> torch.Tensor:
    """Constant linear and angular velocity: the next camera_from_world [4, 4] from the last two.

    With delta = previous @ before_previous^-1 (the last frame-to-frame motion, in the camera frame), the
    prediction is delta @ previous; with no earlier pose it is `previous` itself.
    """
    _check_last("previous", previous, (4, 4))
    if before_previous is None:
        return previous.clone()
    delta = previous @ invert_rigid(before_previous)
    return orthonormalise(delta @ previous)


def orthonormalise(transform: torch.Tensor) -> torch.Tensor:
    """The same transform with its rotation block projected back onto SO(3) (float drift over many products)."""
    u, _, vh = torch.linalg.svd(transform[..., :3, :3])
    out = transform.clone()
    out[..., :3, :3] = u @ vh
    return out


#: The world direction that appears upwards in an image when a world has OpenCV's axes (y down).
OPENCV_UP = (0.0, -1.0, 0.0)


def world_from_camera_looking_at(eyes_world: np.ndarray, target_world: np.ndarray, up_world: np.ndarray, *,
                                 roll_rad: np.ndarray | float | None = None) -> np.ndarray:
    """world_from_camera [..., 4, 4] float64 of OpenCV cameras (x right, y down, z forward) at `eyes_world`
    looking at `target_world`: the one look-at construction (`look_at` is its torch, camera_from_world form).

    The camera's x axis is forward x up, normalised, and its y axis forward x x, so `up_world` appears
    upwards in the image (its part along the optical axis does not matter).

    Args:
        eyes_world: [..., 3] camera centres, world metres.
        target_world: [..., 3] (or [3]) points on the optical axes, world metres.
        up_world: [3] the world direction that appears upwards in the image.
        roll_rad: [...] (or a scalar) a further rotation of each camera about its optical axis, from x towards
            y, in radians; none by default.

    Raises:
        ValueError: `up_world` is parallel to a viewing direction.
    """
    eyes_world = np.asarray(eyes_world, dtype=np.float64)
    forward = np.asarray(target_world, dtype=np.float64) - eyes_world
    forward = forward / np.linalg.norm(forward, axis=-1, keepdims=True)
    right = np.cross(forward, np.asarray(up_world, dtype=np.float64))
    right_norm = np.linalg.norm(right, axis=-1, keepdims=True)
    if np.any(right_norm < 1e-8):
        raise ValueError("up_world: parallel to the viewing direction")
    right = right / right_norm
    down = np.cross(forward, right)
    if roll_rad is not None:
        c, s = np.cos(roll_rad)[..., None], np.sin(roll_rad)[..., None]
        right, down = c * right + s * down, -s * right + c * down
    world_from_camera = np.zeros((*forward.shape[:-1], 4, 4))
    world_from_camera[..., 3, 3] = 1.0
    world_from_camera[..., :3, 0], world_from_camera[..., :3, 1] = right, down
    world_from_camera[..., :3, 2], world_from_camera[..., :3, 3] = forward, eyes_world
    return world_from_camera


def look_at(eye_world: torch.Tensor, target_world: torch.Tensor, up_world: torch.Tensor | None = None) -> torch.Tensor:
    """camera_from_world [4, 4] of an OpenCV camera at `eye_world` [3] looking at `target_world` [3] (metres),
    in `eye_world`'s dtype and on its device (built in float64 by `world_from_camera_looking_at`).

    `up_world` [3] is the world direction that appears upwards in the image (default -y, OpenCV-style).
    """
    def host(t: torch.Tensor) -> np.ndarray:
        return t.detach().cpu().double().numpy()
    up = OPENCV_UP if up_world is None else host(up_world)
    world_from_camera = world_from_camera_looking_at(host(eye_world), host(target_world), up)
    return invert_rigid(torch.from_numpy(world_from_camera)).to(device=eye_world.device, dtype=eye_world.dtype)
