"""The window's poses optimised with the map: the se(3) step is a rigid motion, fixed poses stay, and a
drift injected into tracked poses is removed by mapping, while mapping with fixed poses keeps it."""

from __future__ import annotations

import math

import pytest
import torch

import wsplat
from neds_slam.common.poses import camera_distance_m, look_at, rotation_angle_deg
from neds_slam.configs import LearningRates, MappingConfig, WindowPosesConfig
from neds_slam.slam.back_end.mapping import optimise_map
from neds_slam.slam.back_end.window_poses import WindowPoses, se3_exp
from neds_slam.slam.view import View

from tests.neds_slam.slam_scenes import intrinsics, room_map


def test_the_se3_step_is_a_rigid_motion_that_matches_rodrigues():
    """exp of a twist is rigid, its rotation is Rodrigues' of the rotation vector, and zero is the identity."""
    rotation = torch.tensor([0.1, -0.2, 0.3], dtype=torch.float64)
    transform = se3_exp(rotation, torch.tensor([0.5, 0.0, -0.25], dtype=torch.float64))
    R = transform[:3, :3]
    torch.testing.assert_close(R @ R.T, torch.eye(3, dtype=torch.float64))
    angle = float(rotation.norm())
    axis = rotation / angle
    cross = torch.tensor([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]], dtype=torch.float64)
    rodrigues = torch.eye(3, dtype=torch.float64) + math.sin(angle) * cross + (1 - math.cos(angle)) * cross @ cross
    torch.testing.assert_close(R, rodrigues)
    torch.testing.assert_close(se3_exp(torch.zeros(3), torch.zeros(3)), torch.eye(4))


def _room_views(device, positions, drift=None):
    """Views of the test room rendered at true poses looking down the room; `drift` (frame -> [4, 4]) moves
    the poses the views carry away from the truth, as a drifting tracker would."""
    gmap = room_map(device=device)
    K = intrinsics(device=device)
    g = gmap.render_tensors()
    views, truth = [], {}
    for index, x in enumerate(positions):
        eye = torch.tensor([x, 0.1 * index, 0.4], device=device)
        pose = look_at(eye, torch.tensor([0.3 * x, 0.0, 3.0], device=device))
        out = wsplat.render(g.means, g.opacities, g.colors, pose, K, 64, 48, radii=g.radii)
        depth = torch.where(out.alpha > 0.5, out.depth / out.alpha.clamp_min(1e-6), torch.zeros_like(out.depth))
        carried = pose if drift is None or index not in drift else drift[index] @ pose
        views.append(View(frame_index=index, color=out.color.clamp(0, 1), depth=depth, camera_from_world=carried))
        truth[index] = pose
    return gmap, K, views, truth


def _drift(device):
    """2 cm and about 1 degree off, different for each drifted frame."""
    return {1: se3_exp(torch.tensor([0.0, 0.012, 0.004], device=device), torch.tensor([0.02, -0.01, 0.0], device=device)),
            2: se3_exp(torch.tensor([-0.01, 0.0, 0.008], device=device), torch.tensor([-0.015, 0.0, 0.02], device=device))}


def _errors(views_or_poses, truth):
    return {frame: (100 * float(camera_distance_m(pose, truth[frame])), float(rotation_angle_deg(pose, truth[frame])))
            for frame, pose in views_or_poses.items()}


def _mapping(poses_enabled: bool, iterations: int = 150) -> MappingConfig:
    # The map is the true one: a small means rate lets it settle without taking up the poses' error.
    return MappingConfig(iterations=iterations, lr=LearningRates(means=1e-4, log_radii=0.0, opacity_logits=0.0, colors=0.0),
                         poses=WindowPosesConfig(enabled=poses_enabled, lr_rotation=2e-3, lr_translation=2e-3))


def test_mapping_removes_a_drift_injected_into_the_window_poses(device):
    """Two of three window views carry poses 2 cm / ~1 degree off the truth; mapping with the window's poses
    brings both within 4 mm and 0.25 degrees, and the fixed view (the run's first keyframe) does not move."""
    gmap, K, views, truth = _room_views(device, [0.0, 0.15, -0.15], _drift(device))
    before = _errors({v.frame_index: v.camera_from_world for v in views[1:]}, truth)
    assert all(cm > 1.5 for cm, _ in before.values())
    config = _mapping(True)
    poses = WindowPoses(views, fixed={0}, config=config.poses)
    assert poses.movable == 2
    optimise_map(gmap, views, K, config, generator=torch.Generator().manual_seed(0), poses=poses)
    moved = poses.moved()
    assert set(moved) == {1, 2}
    after = _errors(moved, truth)
    assert all(cm < 0.4 and deg < 0.25 for cm, deg in after.values()), after
    torch.testing.assert_close(poses.camera_from_world(0), truth[0])
    for pose in moved.values():  # rigid: the rotation stays orthonormal
        R = pose[:3, :3]
        torch.testing.assert_close(R @ R.T, torch.eye(3, device=device), atol=1e-6, rtol=0)


def test_with_fixed_poses_mapping_keeps_the_drift(device):
    """The same window mapped with the poses fixed leaves them where tracking put them (the drift stays)."""
    gmap, K, views, truth = _room_views(device, [0.0, 0.15, -0.15], _drift(device))
    config = _mapping(False, iterations=40)
    optimise_map(gmap, views, K, config, generator=torch.Generator().manual_seed(0))
    for view in views[1:]:
        assert 100 * float(camera_distance_m(view.camera_from_world, truth[view.frame_index])) > 1.5


def test_a_view_not_drawn_is_not_moved():
    """Adam steps only the poses whose views were rendered: one iteration moves the current view alone."""
    _, K, views, _ = _room_views("cpu", [0.0, 0.15, -0.15], _drift("cpu"))
    gmap = room_map()
    window = [views[1], views[0], views[2]]  # the current frame first: the first iteration draws it
    poses = WindowPoses(window, fixed={0}, config=WindowPosesConfig(enabled=True, lr_rotation=1e-3, lr_translation=1e-3))
    config = MappingConfig(iterations=1, lr=LearningRates(means=0.0, log_radii=0.0, opacity_logits=0.0, colors=0.0))
    optimise_map(gmap, window, K, config, generator=torch.Generator().manual_seed(0), poses=poses)
    moved = poses.moved()  # frame 1 was drawn, frame 2 was not
    assert set(moved) == {1}
    assert float(camera_distance_m(moved[1], views[1].camera_from_world)) > 0


@pytest.mark.parametrize("fixed", [{0, 1, 2}, set()])
def test_the_movable_count_follows_the_fixed_frames(fixed):
    """Every view not named fixed is a variable, and with all fixed there is nothing to step."""
    _, _, views, _ = _room_views("cpu", [0.0, 0.1, -0.1])
    poses = WindowPoses(views, fixed=fixed, config=WindowPosesConfig(enabled=True))
    assert poses.movable == 3 - len(fixed)
    poses.step()  # no variable or no gradient: nothing happens
    assert poses.moved() == {}
    torch.testing.assert_close(poses.camera_from_world(1), views[1].camera_from_world, atol=0, rtol=0)
