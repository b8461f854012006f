"""benchmarks/toolkit/scenes.py: the room lies on its walls, the render case is what the benchmarks time."""

import math

import torch
from toolkit.scenes import ROOM_MAX, ROOM_MIN, make_case, replica_camera, room_gaussians, yaw_pose


def test_room_gaussians_lie_on_the_five_walls_and_are_about_a_pixel():
    """Every mean is inside the box and on one of its faces other than the near one; radii are 0.5-1.5 px."""
    g = room_gaussians(2000, focal=100.0, seed=3)
    lo, hi = torch.tensor(ROOM_MIN), torch.tensor(ROOM_MAX)
    means = g["means"]
    assert ((means >= lo - 1e-6) & (means <= hi + 1e-6)).all()
    on_face = ((means[:, 0] - lo[0]).abs() < 1e-6) | ((means[:, 0] - hi[0]).abs() < 1e-6) \
        | ((means[:, 1] - lo[1]).abs() < 1e-6) | ((means[:, 1] - hi[1]).abs() < 1e-6) | ((means[:, 2] - hi[2]).abs() < 1e-6)
    assert on_face.all()
    pixels = g["radii"] * 100.0 / means[:, 2]
    assert pixels.min() >= 0.5 and pixels.max() <= 1.5
    assert torch.equal(room_gaussians(2000, focal=100.0, seed=3)["means"], means)  # seeded


def test_replica_camera_scales_the_focal_and_centres_the_principal_point():
    """At 160 x 120 the focal is 600 * 160 / 1200 = 80 px and the centre ((w - 1) / 2, (h - 1) / 2)."""
    K = replica_camera(160, 120)
    assert K[0, 0] == K[1, 1] == 80.0
    assert (K[0, 2], K[1, 2]) == (79.5, 59.5)


def test_make_case_gives_grad_requiring_parameters_and_cotangents_of_the_image_shapes():
    """Parameters require grad, features have the asked width, the cotangents are [H, W, C] images."""
    params, camera_from_world, K, cot = make_case(50, 16, 12, 3, torch.device("cpu"))
    assert all(p.requires_grad for p in params.values())
    assert params["features"].shape == (50, 3)
    assert torch.equal(camera_from_world, torch.eye(4))
    assert cot["color"].shape == (12, 16, 3) and cot["depth"].shape == (12, 16) and cot["features"].shape == (12, 16, 3)
    assert float(K[0, 0]) == 8.0


def test_yaw_pose_turns_about_y_and_moves_along_x():
    """A 90 degree yaw takes +z to +x (column vectors), and x_m is the translation's x."""
    pose = yaw_pose(90.0, x_m=0.25)
    moved = pose[:3, :3] @ torch.tensor([0.0, 0.0, 1.0])
    assert torch.allclose(moved, torch.tensor([1.0, 0.0, 0.0]), atol=1e-6)
    assert pose[0, 3] == 0.25 and math.isclose(float(torch.linalg.det(pose[:3, :3])), 1.0, rel_tol=1e-6)
