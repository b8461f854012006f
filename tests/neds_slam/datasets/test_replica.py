"""Replica loader: values, semantics layouts, range/stride, downscale, overrides and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.neds_slam.datasets.dataset_fixtures import color_image, depth_raw, label_image, make_replica, pose, write_gray, write_rgb

import neds_slam.datasets as datasets
from neds_slam.datasets import DatasetConfig, DatasetError, DatasetFileNotFoundError


def test_frame_values(replica_dir: Path):
    """A frame carries the file's color in [0, 1], depth / 6553.5 in metres, labels and the traj.txt pose."""
    ds = datasets.open(replica_dir)
    assert ds.layout == "replica" and len(ds) == 4 and ds.name == "room0"
    frame = ds[2]
    assert frame.index == 2 and frame.timestamp == pytest.approx(2 / 30)
    np.testing.assert_allclose(frame.color, color_image(2, 16, 12) / 255.0, atol=1e-6)
    assert frame.color.dtype == np.float32 and frame.depth.dtype == np.float32
    np.testing.assert_allclose(frame.depth, depth_raw(2, 16, 12) / 6553.5, rtol=1e-6)
    assert frame.depth[0, 0] == 0.0
    np.testing.assert_array_equal(frame.semantics, label_image(2, 16, 12))
    np.testing.assert_allclose(frame.world_from_camera, pose(2), atol=1e-9)
    assert frame.pose_valid and ds.has_poses and ds.has_semantics
    np.testing.assert_allclose(ds.gt_world_from_camera()[3], pose(3), atol=1e-9)


def test_results_semantics_layout(tmp_path: Path):
    """Labels stored as results/semantic%06d.png are found too."""
    ds = datasets.open(make_replica(tmp_path / "r", semantics="results"))
    np.testing.assert_array_equal(ds[1].semantics, label_image(1, 16, 12))


def test_semantic_nerf_layout(tmp_path: Path):
    """Labels as Semantic-NeRF's semantic_class/semantic_class_N.png are found by frame number."""
    ds = datasets.open(make_replica(tmp_path / "r", semantics="semantic_class"))
    np.testing.assert_array_equal(ds[3].semantics, label_image(3, 16, 12))


def test_no_semantics(tmp_path: Path):
    """Without label images frames have semantics None and the dataset says so."""
    ds = datasets.open(make_replica(tmp_path / "r"))
    assert not ds.has_semantics and ds[0].semantics is None and ds.num_classes is None


def test_range_and_stride(replica_dir: Path):
    """start/stop/stride pick source frames 1 and 3 of [1, 4) with stride 2."""
    ds = datasets.open(replica_dir, DatasetConfig(start=1, stop=10, stride=2))
    assert len(ds) == 2 and ds.source_indices == [1, 3]
    assert ds[1].index == 3
    np.testing.assert_allclose(ds[-1].world_from_camera, pose(3), atol=1e-9)
    with pytest.raises(IndexError):
        ds[2]


def test_downscale_scales_images_and_intrinsics(replica_dir: Path):
    """downscale=2 halves the images and maps K with the pixel-centre convention (cx' = (cx + 0.5) / 2 - 0.5)."""
    ds = datasets.open(replica_dir, DatasetConfig(downscale=2.0))
    frame = ds[0]
    assert (ds.width, ds.height) == (8, 6) and frame.color.shape == (6, 8, 3) and frame.depth.shape == (6, 8)
    assert frame.semantics.shape == (6, 8)
    np.testing.assert_allclose(ds.K, [[10.0, 0, 3.5], [0, 10.0, 2.5], [0, 0, 1]])
    # Area averaging of the 2x2 block, and depth from a pixel of the block (never a blend of two).
    np.testing.assert_allclose(frame.color[1, 2], (color_image(0, 16, 12)[2:4, 4:6] / 255.0).mean(axis=(0, 1)), atol=1e-5)
    assert frame.depth[1, 2] * 6553.5 == pytest.approx(depth_raw(0, 16, 12)[3, 5], abs=0.01)


def test_intrinsics_and_depth_scale_override(replica_dir: Path):
    """fx/cy and depth_scale overrides replace the file's values (applied before downscale)."""
    ds = datasets.open(replica_dir, DatasetConfig(fx=30.0, cy=4.0, depth_scale=1000.0))
    np.testing.assert_allclose(ds.K, [[30.0, 0, 7.5], [0, 20.0, 4.0], [0, 0, 1]])
    np.testing.assert_allclose(ds[0].depth, depth_raw(0, 16, 12) / 1000.0, rtol=1e-6)


def test_max_depth_invalidates_far_pixels(replica_dir: Path):
    """max_depth_m turns depths beyond it into 0."""
    ds = datasets.open(replica_dir, DatasetConfig(max_depth_m=0.16))
    depth = ds[0].depth
    expected = depth_raw(0, 16, 12) / 6553.5
    expected[expected > 0.16] = 0
    np.testing.assert_allclose(depth, expected, rtol=1e-6)


def test_replica_default_intrinsics_need_replica_size(tmp_path: Path):
    """Without camera.yaml a non-1200x680 image is an error unless all of fx, fy, cx, cy are given."""
    root = make_replica(tmp_path / "r", camera=False)
    with pytest.raises(DatasetError, match="1200x680"):
        datasets.open(root)
    ds = datasets.open(root, DatasetConfig(fx=5.0, fy=5.0, cx=7.5, cy=5.5))
    assert (ds.width, ds.height) == (16, 12) and ds.K[0, 0] == 5.0


def test_missing_results_folder(tmp_path: Path):
    """A Replica folder without results/ names the missing folder."""
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "traj.txt").write_text("")
    with pytest.raises(DatasetFileNotFoundError, match="results"):
        datasets.open(tmp_path / "r", DatasetConfig(type="replica"))


def test_missing_traj(replica_dir: Path):
    """A missing traj.txt is a FileNotFoundError naming it."""
    (replica_dir / "traj.txt").unlink()
    with pytest.raises(FileNotFoundError, match="traj.txt"):
        datasets.open(replica_dir)


def test_empty_sequence(tmp_path: Path):
    """results/ without frames is an empty-sequence error."""
    (tmp_path / "r" / "results").mkdir(parents=True)
    (tmp_path / "r" / "traj.txt").write_text("")
    with pytest.raises(DatasetError, match="empty sequence"):
        datasets.open(tmp_path / "r")


def test_count_mismatch(replica_dir: Path):
    """A missing depth frame is reported at open time with both counts."""
    (replica_dir / "results" / "depth000003.png").unlink()
    with pytest.raises(DatasetError, match="4 color frames but 3 depth"):
        datasets.open(replica_dir)


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("1 2 3", "expected 16 numbers"),
        ("1 0 0 0 0 1 0 0 0 0 1 x 0 0 0 1", "not 16 numbers"),
        ("2 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1", "not orthonormal"),
        ("1 0 0 nan 0 1 0 0 0 0 1 0 0 0 0 1", "non-finite"),
        ("1 0 0 0 0 1 0 0 0 0 -1 0 0 0 0 1", "reflection"),
    ],
)
def test_bad_trajectory_line(replica_dir: Path, line: str, message: str):
    """A malformed, non-rigid or non-finite pose names traj.txt and its line."""
    lines = (replica_dir / "traj.txt").read_text().splitlines()
    lines[2] = line
    (replica_dir / "traj.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(DatasetError, match=f"traj.txt: line 3: .*{message}"):
        datasets.open(replica_dir)


def test_pose_count_mismatch(replica_dir: Path):
    """Fewer poses than frames is an error at open time."""
    lines = (replica_dir / "traj.txt").read_text().splitlines()
    (replica_dir / "traj.txt").write_text("\n".join(lines[:3]) + "\n")
    with pytest.raises(DatasetError, match="3 poses for 4 frames"):
        datasets.open(replica_dir)


def test_color_depth_size_mismatch_at_read(replica_dir: Path):
    """A depth image of another size fails when that frame is read, naming the depth file."""
    write_gray(replica_dir / "results" / "depth000001.png", depth_raw(1, 8, 6))
    ds = datasets.open(replica_dir)
    ds[0]
    with pytest.raises(DatasetError, match=r"depth000001.png: depth is 8x6 but color is 16x12"):
        ds[1]


def test_depth_not_16_bit_at_read(replica_dir: Path):
    """An 8-bit depth image is rejected when read."""
    write_gray(replica_dir / "results" / "depth000002.png", np.full((12, 16), 7, np.uint8))
    with pytest.raises(DatasetError, match="depth000002.png: depth image must be 16-bit"):
        datasets.open(replica_dir)[2]


def test_truncated_color_at_read(replica_dir: Path):
    """A truncated color PNG is rejected when read, naming it."""
    path = replica_dir / "results" / "frame000001.png"
    path.write_bytes(path.read_bytes()[:-30])
    with pytest.raises(DatasetError, match="frame000001.png: PNG file is truncated"):
        datasets.open(replica_dir)[1]


def test_wrong_color_size_at_read(replica_dir: Path):
    """A color frame of another size than the first is rejected when read."""
    write_rgb(replica_dir / "results" / "frame000003.png", color_image(3, 10, 10))
    with pytest.raises(DatasetError, match="frame000003.png: color is 10x10, expected 16x12"):
        datasets.open(replica_dir)[3]


def test_semantic_count_mismatch(replica_dir: Path):
    """A missing label image is reported at open time."""
    next((replica_dir / "semantic_ids").glob("*_3.png")).unlink()
    with pytest.raises(DatasetError, match="3 semantic images for 4 frames"):
        datasets.open(replica_dir)
