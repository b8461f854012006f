"""TUM RGB-D loader: association, pose interpolation, built-in intrinsics and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.neds_slam.datasets.dataset_fixtures import color_image, depth_raw, make_tum

import neds_slam.datasets as datasets
from neds_slam.datasets import DatasetConfig, DatasetError, DatasetFileNotFoundError
from neds_slam.datasets.tum import TUM_INTRINSICS, associate

@pytest.fixture
def tum_dir(tmp_path: Path) -> Path:
    """A small TUM sequence folder."""
    return make_tum(tmp_path / "rgbd_dataset_freiburg2_xyz")


def test_association_drops_unpaired_color(tum_dir: Path):
    """Colors pair with the nearest depth within 0.08 s; the color at 10.2 (nearest depth 0.11 s away) is dropped."""
    ds = datasets.open(tum_dir)
    assert ds.layout == "tum" and len(ds) == 3
    np.testing.assert_allclose(ds.timestamps(), [10.0, 10.1, 10.3])
    frame = ds[2]
    np.testing.assert_allclose(frame.color, color_image(3, 640, 480) / 255.0, atol=1e-6)
    # Color 10.30 pairs with depth 10.31 (written from depth_raw(2)), not with the later 10.35.
    np.testing.assert_allclose(frame.depth, depth_raw(2, 640, 480) / 5000.0, rtol=1e-6)


def test_associate_function():
    """associate() pairs by nearest time and respects the threshold."""
    pairs = associate(np.array([0.0, 1.0, 2.0]), np.array([0.05, 1.5, 1.97]), 0.08)
    assert pairs == [(0, 0), (2, 2)]


def test_pose_interpolated_to_color_time(tum_dir: Path):
    """The pose at 10.1 is halfway between the samples at 10.05 and 10.15: x = 0.1, 45 degrees about z."""
    frame = datasets.open(tum_dir)[1]
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    expected = np.array([[c, -s, 0, 0.1], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    np.testing.assert_allclose(frame.world_from_camera, expected, atol=1e-9)
    assert frame.pose_valid


def test_frame_outside_groundtruth_has_no_pose(tum_dir: Path):
    """A color frame after the last groundtruth sample keeps pose_valid False and no pose."""
    frame = datasets.open(tum_dir)[2]
    assert frame.world_from_camera is None and not frame.pose_valid
    assert np.isnan(datasets.open(tum_dir).gt_world_from_camera()[2]).all()


def test_builtin_intrinsics_from_folder_name(tum_dir: Path):
    """A freiburg2 folder gets fr2's published intrinsics at 640x480."""
    ds = datasets.open(tum_dir)
    fx, fy, cx, cy = TUM_INTRINSICS["freiburg2"]
    np.testing.assert_allclose(ds.K, [[fx, 0, cx], [0, fy, cy], [0, 0, 1]])
    assert (ds.width, ds.height) == (640, 480) and ds.depth_scale == 5000.0


def test_unknown_camera_needs_intrinsics(tmp_path: Path):
    """A folder whose name does not tell fr1/fr2/fr3 needs fx, fy, cx, cy."""
    root = make_tum(tmp_path / "my_sequence")
    with pytest.raises(DatasetError, match="Freiburg camera"):
        datasets.open(root)
    ds = datasets.open(root, DatasetConfig(fx=500.0, fy=500.0, cx=319.5, cy=239.5))
    assert ds.K[0, 0] == 500.0


def test_without_groundtruth(tmp_path: Path):
    """Without groundtruth.txt the dataset has no poses."""
    ds = datasets.open(make_tum(tmp_path / "fr1_desk", groundtruth=False))
    assert not ds.has_poses and ds[0].world_from_camera is None


def test_max_time_difference_config(tum_dir: Path):
    """A looser association threshold keeps the 10.2 color frame."""
    assert len(datasets.open(tum_dir, DatasetConfig(max_time_difference_s=0.2))) == 4


@pytest.mark.parametrize(
    ("line", "message"),
    [("10.3 1 2 3 0 0 0", "8 numbers"), ("10.3 1 2 3 0 0 0 2", "quaternion norm"), ("10.3 inf 0 0 0 0 0 1", "non-finite")],
)
def test_bad_groundtruth_line(tum_dir: Path, line: str, message: str):
    """A malformed groundtruth line is reported with the file and line number."""
    with (tum_dir / "groundtruth.txt").open("a") as f:
        f.write(line + "\n")
    with pytest.raises(DatasetError, match=f"groundtruth.txt: line 6: .*{message}"):
        datasets.open(tum_dir)


def test_listed_image_missing(tum_dir: Path):
    """An image listed in rgb.txt that does not exist fails at open time, named."""
    next((tum_dir / "rgb").glob("10.100000.png")).unlink()
    with pytest.raises(DatasetFileNotFoundError, match="10.100000.png"):
        datasets.open(tum_dir)


def test_bad_list_line(tum_dir: Path):
    """A line of rgb.txt that is not 'timestamp filename' names the file and line."""
    with (tum_dir / "rgb.txt").open("a") as f:
        f.write("oops\n")
    with pytest.raises(DatasetError, match="rgb.txt: line 6"):
        datasets.open(tum_dir)


def test_no_pairs_is_empty(tum_dir: Path):
    """No color/depth pair within the threshold is an empty-sequence error."""
    with pytest.raises(DatasetError, match="empty sequence"):
        datasets.open(tum_dir, DatasetConfig(max_time_difference_s=1e-4))


def test_association_is_one_to_one():
    """Two color frames never share a depth image: the closer pair wins, the other takes its next best."""
    pairs = associate(np.array([1.00, 1.03, 1.20]), np.array([1.01, 1.07]), 0.08)
    assert pairs == [(0, 0), (1, 1)]
    assert len({d for _, d in pairs}) == len(pairs)
