"""VCVP's virtual cameras: rotations by exactly theta about the right axis through the focal point."""

import math

import pytest
import torch

from neds_slam.configs import VirtualViews
from neds_slam.common.poses import invert_rigid, look_at, rotation_angle_deg
from neds_slam.slam.map.view_pruning import CONFIGURATIONS, focal_depth_m, orbit_about_focal_point, virtual_cameras


def _pose() -> torch.Tensor:
    """A camera somewhere in the room looking obliquely down at a point (camera_from_world)."""
    return look_at(torch.tensor([0.4, -1.2, -2.0]), torch.tensor([0.1, 0.3, 1.5]))


def _centre(camera_from_world: torch.Tensor) -> torch.Tensor:
    return invert_rigid(camera_from_world)[..., :3, 3]


@pytest.mark.parametrize("axis", [0, 1])
@pytest.mark.parametrize("angle_deg", [5.0, -15.0])
def test_orbit_rotates_by_theta_about_the_camera_axis_through_the_pivot(axis, angle_deg):
    real = _pose()
    depth = torch.tensor(2.5)
    virtual = orbit_about_focal_point(real, depth, axis, math.radians(angle_deg))
    world_from_real, world_from_virtual = invert_rigid(real), invert_rigid(virtual)
    pivot = world_from_real[:3, :3] @ torch.tensor([0.0, 0.0, 2.5]) + world_from_real[:3, 3]
    # The relative rotation is exactly theta, about the real camera's own axis.
    assert float(rotation_angle_deg(real, virtual)) == pytest.approx(abs(angle_deg), abs=1e-3)
    relative = world_from_real[:3, :3].T @ world_from_virtual[:3, :3]  # virtual axes in real camera coords
    rotation_axis = torch.tensor([relative[2, 1] - relative[1, 2], relative[0, 2] - relative[2, 0],
                                  relative[1, 0] - relative[0, 1]])
    expected = torch.zeros(3)
    expected[axis] = math.copysign(1.0, angle_deg)
    assert torch.allclose(rotation_axis / rotation_axis.norm(), expected, atol=1e-4)
    # The centre moved on the circle about the pivot, in the plane normal to that axis.
    offset_real, offset_virtual = _centre(real) - pivot, _centre(virtual) - pivot
    assert float(offset_virtual.norm()) == pytest.approx(float(offset_real.norm()), abs=1e-4)
    world_axis = world_from_real[:3, axis]
    assert abs(float(offset_virtual @ world_axis)) < 1e-4
    cosine = float(offset_real @ offset_virtual) / float(offset_real.norm() * offset_virtual.norm())
    assert math.degrees(math.acos(min(1.0, cosine))) == pytest.approx(abs(angle_deg), abs=1e-2)
    # And it still looks at the pivot: the pivot is on its optical axis at the same depth.
    pivot_in_virtual = virtual[:3, :3] @ pivot + virtual[:3, 3]
    assert torch.allclose(pivot_in_virtual, torch.tensor([0.0, 0.0, 2.5]), atol=1e-4)


def test_positive_yaw_swings_the_camera_in_its_horizontal_plane():
    """VC1 (+theta about y, OpenCV y down) swings the camera to the left of the pivot (-x), forward
    (+z), at the same height: it looks to its right, at the pivot."""
    real = torch.eye(4)
    virtual = orbit_about_focal_point(real, torch.tensor(2.0), 1, math.radians(10))
    centre = _centre(virtual)
    assert abs(float(centre[1])) < 1e-6  # stays at the same height
    assert float(centre[0]) < 0  # swung left of the pivot, looking right
    assert float(centre[2]) > 0


@pytest.mark.parametrize("views,names", [(VirtualViews.A, ("VC1", "VC2")), (VirtualViews.B, ("VC3", "VC4")),
                                         (VirtualViews.C, ("VC1", "VC2", "VC3", "VC4"))])
def test_configurations_give_their_cameras(views, names):
    assert CONFIGURATIONS[views] == names
    poses = torch.stack([_pose(), look_at(torch.tensor([1.0, 0.0, 0.0]), torch.tensor([0.0, 0.0, 3.0]))])
    depths = torch.tensor([2.0, 3.0])
    cams = virtual_cameras(poses, depths, 12.0, views)
    assert cams.shape == (2, len(names), 4, 4)
    axes = {"VC1": (1, 12.0), "VC2": (1, -12.0), "VC3": (0, 12.0), "VC4": (0, -12.0)}
    for f in range(2):
        for v, name in enumerate(names):
            axis, angle = axes[name]
            want = orbit_about_focal_point(poses[f], depths[f], axis, math.radians(angle))
            assert torch.allclose(cams[f, v], want, atol=1e-6)


def test_focal_depth_is_the_median_valid_depth():
    depth = torch.zeros(40, 40)
    depth[::4, ::4] = torch.linspace(1.0, 3.0, 100).view(10, 10)
    depth[0, 0] = 0.0  # invalid pixels are ignored
    assert float(focal_depth_m(depth)) == pytest.approx(float(depth[::4, ::4][depth[::4, ::4] > 0].median()))
    assert float(focal_depth_m(torch.zeros(8, 8))) == 1.0
