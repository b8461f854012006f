"""Pose helpers: quaternion conversions, slerp and the rigidity check."""

from __future__ import annotations

import numpy as np

from neds_slam.datasets.poses import quat_xyzw_from_rotation, rigidity_problem, rotation_from_quat_xyzw, slerp_xyzw


def random_rotations(n: int, seed: int = 0) -> np.ndarray:
    """n random rotation matrices (QR of Gaussian matrices, determinant fixed to +1)."""
    q, r = np.linalg.qr(np.random.default_rng(seed).normal(size=(n, 3, 3)))
    q = q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]
    q[np.linalg.det(q) < 0, :, 0] *= -1
    return q


def test_known_quaternion():
    """(x, y, z, w) = (0, 0, sin 45, cos 45) is +90 degrees about z: x goes to y."""
    s = np.sqrt(0.5)
    R = rotation_from_quat_xyzw(np.array([0.0, 0.0, s, s]))
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)


def test_quaternion_round_trip():
    """Rotation -> quaternion -> rotation is the identity map, including near-180-degree rotations."""
    rotations = np.concatenate([random_rotations(200), np.diag([1.0, -1.0, -1.0])[None], np.diag([-1.0, -1.0, 1.0])[None]])
    q = quat_xyzw_from_rotation(rotations)
    assert np.all(q[:, 3] >= 0)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(rotation_from_quat_xyzw(q), rotations, atol=1e-10)


def test_slerp_midpoint():
    """Halfway between identity and 90 degrees about x is 45 degrees about x."""
    s = np.sqrt(0.5)
    q = slerp_xyzw(np.array([0.0, 0, 0, 1]), np.array([s, 0, 0, s]), 0.5)
    np.testing.assert_allclose(q, [np.sin(np.pi / 8), 0, 0, np.cos(np.pi / 8)], atol=1e-12)


def test_rigidity_problems():
    """Rigid transforms pass; scale, shear, reflection, a bad last row and NaN are each named."""
    good = np.eye(4)
    good[:3, :3] = random_rotations(1)[0]
    assert rigidity_problem(good) is None
    cases = {"not orthonormal": np.diag([1.1, 1, 1, 1]), "reflection": np.diag([-1.0, 1, 1, 1]), "last row": np.eye(4) + np.eye(4)[3:] * 0}
    cases["last row"][3, 0] = 0.5
    sheared = np.eye(4)
    sheared[0, 1] = 0.2
    cases["not orthonormal (scaled or sheared)"] = sheared
    nan = np.eye(4)
    nan[0, 3] = np.nan
    cases["non-finite"] = nan
    for words, matrix in cases.items():
        assert words in rigidity_problem(matrix)
