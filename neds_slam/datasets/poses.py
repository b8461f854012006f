"""Pose helpers shared by the loaders and the trajectory tools: checks, quaternions, interpolation.

Quaternions here are numpy arrays in the order their name says (`xyzw` is TUM's file order); the
torch-facing APIs of the project use `wxyz`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from neds_slam.datasets.errors import DatasetError
from neds_slam.datasets.files import read_dataset_text

# Text files store ~6-9 significant digits, so a rotation read back is orthonormal only to about 1e-6;
# 1e-3 still rejects anything that is not a rotation (a scale or shear of 0.1 %).
RIGID_TOLERANCE = 1e-3


def rigidity_problem(transform: np.ndarray) -> str | None:
    """Why a 4x4 matrix is not a rigid transform, or None if it is.

    Args:
        transform: float [4, 4] homogeneous transform.
    """
    if transform.shape != (4, 4):
        return f"expected a 4x4 matrix, got shape {transform.shape}"
    if not np.all(np.isfinite(transform)):
        return "pose has non-finite entries"
    if np.max(np.abs(transform[3] - np.array([0.0, 0.0, 0.0, 1.0]))) > RIGID_TOLERANCE:
        return f"last row of the pose is {transform[3].tolist()}, not [0, 0, 0, 1]"
    rotation = transform[:3, :3]
    if np.max(np.abs(rotation.T @ rotation - np.eye(3))) > RIGID_TOLERANCE:
        return "rotation part of the pose is not orthonormal (scaled or sheared)"
    if np.linalg.det(rotation) < 0:
        return "rotation part of the pose is a reflection (determinant -1)"
    return None


def check_rigid(transform: np.ndarray, path: str | Path, where: str) -> np.ndarray:
    """Return `transform` as float64 or raise a DatasetError naming the file and the line/frame.

    Args:
        transform: float [4, 4] homogeneous transform.
        path: File it came from (for the message).
        where: Location inside the file, e.g. "line 3".
    """
    transform = np.asarray(transform, dtype=np.float64)
    problem = rigidity_problem(transform)
    if problem is not None:
        raise DatasetError(path, f"{where}: {problem}")
    return transform


def rotation_from_quat_xyzw(quat_xyzw: np.ndarray) -> np.ndarray:
    """Rotation matrices from unit quaternions.

    Args:
        quat_xyzw: float [..., 4] quaternions (x, y, z, w); normalised here.

    Returns:
        float64 [..., 3, 3] rotation matrices.
    """
    q = np.asarray(quat_xyzw, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def quat_xyzw_from_rotation(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation matrices, with w >= 0.

    Args:
        rotation: float [..., 3, 3] rotation matrices.

    Returns:
        float64 [..., 4] quaternions (x, y, z, w).
    """
    R = np.asarray(rotation, dtype=np.float64)
    # Build all four candidates (Shepperd) and keep the best conditioned one per matrix, since dividing
    # by a small component loses precision.
    trace = R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2]
    diag = np.stack([R[..., 0, 0], R[..., 1, 1], R[..., 2, 2], trace], axis=-1)
    best = np.argmax(diag, axis=-1)
    candidates = np.stack(
        [
            np.stack([1 + 2 * R[..., 0, 0] - trace, R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0], R[..., 2, 1] - R[..., 1, 2]], -1),
            np.stack([R[..., 0, 1] + R[..., 1, 0], 1 + 2 * R[..., 1, 1] - trace, R[..., 1, 2] + R[..., 2, 1], R[..., 0, 2] - R[..., 2, 0]], -1),
            np.stack([R[..., 0, 2] + R[..., 2, 0], R[..., 1, 2] + R[..., 2, 1], 1 + 2 * R[..., 2, 2] - trace, R[..., 1, 0] - R[..., 0, 1]], -1),
            np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1], 1 + trace], -1),
        ],
        axis=-2,
    )
    q = np.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0, -q, q)


def transform_from_translation_quat(translation: np.ndarray, quat_xyzw: np.ndarray) -> np.ndarray:
    """4x4 transforms from translations and quaternions.

    Args:
        translation: float [..., 3].
        quat_xyzw: float [..., 4] quaternions (x, y, z, w).

    Returns:
        float64 [..., 4, 4].
    """
    translation = np.asarray(translation, dtype=np.float64)
    out = np.zeros(translation.shape[:-1] + (4, 4))
    out[..., :3, :3] = rotation_from_quat_xyzw(quat_xyzw)
    out[..., :3, 3] = translation
    out[..., 3, 3] = 1.0
    return out


def slerp_xyzw(q0: np.ndarray, q1: np.ndarray, fraction: float) -> np.ndarray:
    """Spherical interpolation between two unit quaternions (x, y, z, w), fraction in [0, 1]."""
    q0 = q0 / np.linalg.norm(q0)
    q1 = q1 / np.linalg.norm(q1)
    dot = float(np.dot(q0, q1))
    if dot < 0.0:  # q and -q are the same rotation; take the short way round.
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + fraction * (q1 - q0)
        return q / np.linalg.norm(q)
    angle = np.arccos(dot)
    return (np.sin((1 - fraction) * angle) * q0 + np.sin(fraction * angle) * q1) / np.sin(angle)


def read_matrix_file(path: Path) -> np.ndarray:
    """Parse a whitespace-separated text matrix (ScanNet pose and intrinsic files).

    Returns:
        float64 [rows, cols]; non-finite values are kept (ScanNet marks lost poses with inf).
    """
    try:
        rows = [[float(v) for v in line.split()] for line in read_dataset_text(path).splitlines() if line.strip()]
    except (ValueError, UnicodeDecodeError) as error:
        raise DatasetError(path, f"not a numeric matrix file ({error})") from None
    if not rows or any(len(r) != len(rows[0]) for r in rows):
        raise DatasetError(path, "matrix file is empty or its rows have different lengths")
    return np.array(rows, dtype=np.float64)
