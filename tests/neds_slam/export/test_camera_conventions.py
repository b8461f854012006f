"""Camera conventions: OpenCV camera axes to USD camera axes, and intrinsics as USD lens attributes."""

import json

import numpy as np
import pytest
from pxr import Gf

from neds_slam.export import CameraIntrinsics, ExportError, usd_lens, world_from_usd_camera
from neds_slam.export.camera_conventions import OPENCV_CAMERA_FROM_USD_CAMERA


def _random_pose(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = q, rng.normal(size=3)
    return pose


def test_point_in_front_of_our_camera_is_in_front_of_the_usd_camera():
    """A point at +z in the OpenCV camera is at -z (in front, USD looks down -z) in the USD camera, y flipped."""
    world_from_camera = _random_pose(0)
    point_camera = np.array([0.3, 0.2, 2.0, 1.0])  # right, below the centre, 2 m ahead
    point_world = world_from_camera @ point_camera
    point_usd = np.linalg.inv(world_from_usd_camera(world_from_camera)) @ point_world
    np.testing.assert_allclose(point_usd, [0.3, -0.2, -2.0, 1.0], atol=1e-12)


def test_conversion_is_batched_and_self_inverse():
    """The conversion maps [F, 4, 4] batches pose by pose, and applying the axis flip twice is identity."""
    poses = np.stack([_random_pose(i) for i in range(3)])
    converted = world_from_usd_camera(poses)
    for pose, usd in zip(poses, converted):
        np.testing.assert_allclose(usd, pose @ OPENCV_CAMERA_FROM_USD_CAMERA)
    np.testing.assert_allclose(world_from_usd_camera(converted), poses)
    with pytest.raises(ValueError, match="world_from_camera"):
        world_from_usd_camera(np.eye(3))


def _project_with_gf(intrinsics: CameraIntrinsics, point_opencv_camera: np.ndarray) -> np.ndarray:
    """Project a camera-frame point through a Gf.Camera built from our USD lens attributes; pixels (u, v)."""
    lens = usd_lens(intrinsics)
    camera = Gf.Camera(Gf.Matrix4d(1.0), Gf.Camera.Perspective, lens["horizontalAperture"],
                       lens["verticalAperture"], lens["horizontalApertureOffset"], lens["verticalApertureOffset"],
                       lens["focalLength"])
    # Window fit "None": the frustum window is exactly the aperture, whatever the aspect ratio.
    frustum = camera.frustum
    point_usd = OPENCV_CAMERA_FROM_USD_CAMERA[:3, :3] @ point_opencv_camera
    ndc = frustum.ComputeProjectionMatrix().Transform(Gf.Vec3d(*point_usd))
    u = (ndc[0] + 1.0) / 2.0 * intrinsics.width - 0.5
    v = (1.0 - ndc[1]) / 2.0 * intrinsics.height - 0.5
    return np.array([u, v])


@pytest.mark.parametrize("intrinsics", [CameraIntrinsics(640, 480, 525.0, 525.0, 319.5, 239.5),
                                        CameraIntrinsics(1200, 680, 600.0, 610.0, 599.5 + 17.0, 339.5 - 9.0)])
def test_usd_lens_reproduces_the_pinhole_projection(intrinsics):
    """USD's own frustum maps camera points to the pixels K gives, off-centre principal point and fx != fy too."""
    for point in ([0.0, 0.0, 1.0], [0.4, -0.3, 2.5], [-1.0, 0.7, 3.0]):
        point = np.asarray(point)
        expected = (intrinsics.K @ point)[:2] / point[2]
        np.testing.assert_allclose(_project_with_gf(intrinsics, point), expected, atol=1e-6)


def test_usd_lens_values():
    """Apertures sit on a 36-unit-wide film back and the focal length scales with it."""
    lens = usd_lens(CameraIntrinsics(640, 480, 320.0, 320.0, 319.5, 239.5))
    assert lens["horizontalAperture"] == 36.0 and lens["verticalAperture"] == pytest.approx(27.0)
    assert lens["focalLength"] == pytest.approx(18.0)
    assert lens["horizontalApertureOffset"] == 0.0 and lens["verticalApertureOffset"] == 0.0


def test_resized_keeps_the_field_of_view():
    """Halving the image halves fx, fy and maps the pixel-centre principal point consistently."""
    half = CameraIntrinsics(640, 480, 500.0, 500.0, 319.5, 239.5).resized(320, 240)
    assert (half.fx, half.fy, half.cx, half.cy) == (250.0, 250.0, 159.5, 119.5)


def test_from_json_errors_name_the_file(tmp_path):
    """Missing keys and unreadable files raise ExportError naming the file."""
    path = tmp_path / "intrinsics.json"
    path.write_text(json.dumps({"width": 4, "height": 3, "fx": 2.0}))
    with pytest.raises(ExportError, match=r"intrinsics.json.*fy, cx, cy"):
        CameraIntrinsics.from_json(path)
    with pytest.raises(ExportError, match="nothere.json"):
        CameraIntrinsics.from_json(tmp_path / "nothere.json")
    path.write_text(json.dumps({"width": 4, "height": 3, "fx": 2.0, "fy": 2.0, "cx": 1.5, "cy": 1.0}))
    assert CameraIntrinsics.from_json(path).K[0, 2] == 1.5
