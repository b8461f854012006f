"""Pose parametrisation (wxyz quaternion + translation -> camera_from_world) and the constant-velocity model."""

import math

import numpy as np
import pytest
import torch

from neds_slam.common.poses import (camera_distance_m, invert_rigid, look_at, pose_from_quat_translation,
                             predict_constant_velocity, quat_translation_from_pose, quat_to_rotmat, rotation_angle_deg,
                             rotmat_to_quat, world_from_camera_looking_at)


def _random_quats(n: int) -> torch.Tensor:
    q = torch.randn(n, 4, generator=torch.Generator().manual_seed(0))
    return q / q.norm(dim=-1, keepdim=True)


def test_quaternion_round_trip():
    """rotmat_to_quat inverts quat_to_rotmat up to the sign of q, for random rotations."""
    q = _random_quats(64)
    back = rotmat_to_quat(quat_to_rotmat(q))
    sign = torch.where(q[:, :1] < 0, -1.0, 1.0)
    torch.testing.assert_close(back, q * sign, atol=1e-5, rtol=0)


def test_known_rotation_about_z():
    """A 90 degree turn about z (wxyz = cos45, 0, 0, sin45) maps x to y."""
    q = torch.tensor([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])
    torch.testing.assert_close(quat_to_rotmat(q) @ torch.tensor([1.0, 0.0, 0.0]), torch.tensor([0.0, 1.0, 0.0]),
                               atol=1e-6, rtol=0)


def test_pose_split_and_inverse():
    """quat_translation_from_pose inverts pose_from_quat_translation; invert_rigid gives the identity product."""
    q, t = _random_quats(5), torch.randn(5, 3)
    pose = pose_from_quat_translation(q, t)
    q2, t2 = quat_translation_from_pose(pose)
    torch.testing.assert_close(pose_from_quat_translation(q2, t2), pose, atol=1e-5, rtol=0)
    torch.testing.assert_close(pose @ invert_rigid(pose), torch.eye(4).expand(5, 4, 4), atol=1e-5, rtol=0)


def test_constant_velocity_repeats_the_last_motion():
    """Poses moving by a fixed rigid step are extrapolated exactly by the motion model."""
    step = pose_from_quat_translation(torch.tensor([math.cos(0.05), 0.0, math.sin(0.05), 0.0]), torch.tensor([0.02, 0.0, 0.01]))
    p0 = torch.eye(4)
    p1 = step @ p0
    p2 = step @ p1
    torch.testing.assert_close(predict_constant_velocity(p1, p0), p2, atol=1e-6, rtol=0)
    torch.testing.assert_close(predict_constant_velocity(p1, None), p1)


def test_distances_between_poses():
    """camera_distance_m and rotation_angle_deg measure a known offset between two cameras."""
    a = look_at(torch.tensor([0.0, 0.0, 0.0]), torch.tensor([0.0, 0.0, 1.0]))
    b = look_at(torch.tensor([0.3, 0.0, 0.4]), torch.tensor([0.3, 0.0, 1.4]))
    assert abs(float(camera_distance_m(a, b)) - 0.5) < 1e-6
    assert float(rotation_angle_deg(a, b)) < 1e-2
    c = look_at(torch.tensor([0.0, 0.0, 0.0]), torch.tensor([1.0, 0.0, 1.0]))
    assert abs(float(rotation_angle_deg(a, c)) - 45.0) < 1e-3


def test_look_at_convention_opencv_axes_camera_from_world():
    """look_at is camera_from_world with OpenCV axes: the target lies on +z, up_world appears towards -y
    (up in the image), x points right; the identity is a camera at the origin looking down +z."""
    torch.testing.assert_close(look_at(torch.zeros(3), torch.tensor([0.0, 0.0, 2.0])), torch.eye(4))
    eye, target, up = torch.tensor([1.0, -2.0, 0.5]), torch.tensor([0.0, 1.0, 0.7]), torch.tensor([0.0, 0.0, 1.0])
    camera_from_world = look_at(eye, target, up)
    target_camera = camera_from_world[:3, :3] @ target + camera_from_world[:3, 3]
    torch.testing.assert_close(target_camera[:2], torch.zeros(2), atol=1e-6, rtol=0)
    assert float(target_camera[2]) == pytest.approx(float((target - eye).norm()), rel=1e-6)
    up_camera = camera_from_world[:3, :3] @ up
    assert float(up_camera[1]) < 0 and abs(float(up_camera[0])) < 1e-6
    # x = y cross z: a right-handed camera, and the world_from_camera form is its inverse.
    torch.testing.assert_close(torch.det(camera_from_world[:3, :3]), torch.tensor(1.0), atol=1e-6, rtol=0)
    world_from_camera = world_from_camera_looking_at(eye.double().numpy(), target.double().numpy(), up.double().numpy())
    torch.testing.assert_close(torch.from_numpy(world_from_camera).float() @ camera_from_world, torch.eye(4),
                               atol=1e-6, rtol=0)


def test_look_at_roll_turns_x_towards_y_and_parallel_up_is_refused():
    """A quarter-turn roll makes the camera's x axis the unrolled y axis; an up along the view is an error."""
    eye, target, up = np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([0.0, -1.0, 0.0])
    plain = world_from_camera_looking_at(eye, target, up)
    rolled = world_from_camera_looking_at(eye, target, up, roll_rad=np.pi / 2)
    np.testing.assert_allclose(rolled[:3, 0], plain[:3, 1], atol=1e-12)
    np.testing.assert_allclose(rolled[:3, 1], -plain[:3, 0], atol=1e-12)
    with pytest.raises(ValueError, match="up_world"):
        world_from_camera_looking_at(eye, target, np.array([0.0, 0.0, 1.0]))
