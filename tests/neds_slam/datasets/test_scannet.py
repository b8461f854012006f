"""ScanNet loader: color resized to the depth size, depth intrinsics, inf poses flagged, labels, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.neds_slam.datasets.dataset_fixtures import DEPTH_K, color_image, depth_raw, label_image, make_scannet, pose, write_matrix, write_rgb

import neds_slam.datasets as datasets
from neds_slam.datasets import DatasetError, DatasetFileNotFoundError

@pytest.fixture
def scannet_dir(tmp_path: Path) -> Path:
    """A small ScanNet scene."""
    return make_scannet(tmp_path / "scene0000_00")


def test_frames_at_depth_size(scannet_dir: Path):
    """Color and labels come at the depth size with the depth intrinsics; depth is raw / 1000."""
    ds = datasets.open(scannet_dir)
    assert ds.layout == "scannet" and len(ds) == 3 and (ds.width, ds.height) == (16, 12)
    np.testing.assert_allclose(ds.K, DEPTH_K)
    frame = ds[2]
    assert frame.color.shape == (12, 16, 3)
    np.testing.assert_allclose(frame.depth, depth_raw(2, 16, 12) / 1000.0, rtol=1e-6)
    # Nearest resampling of labels: output pixel (u, v) takes source pixel (2u + 1, 2v + 1).
    np.testing.assert_array_equal(frame.semantics, label_image(2, 32, 24)[1::2, 1::2])
    np.testing.assert_allclose(frame.world_from_camera, pose(2), atol=1e-5)


def test_color_is_area_resized(scannet_dir: Path):
    """A resized color pixel is the mean of its 2x2 source block (JPEG tolerance)."""
    frame = datasets.open(scannet_dir)[0]
    source = color_image(0, 32, 24)[4:6, 6:8] / 255.0
    np.testing.assert_allclose(frame.color[2, 3], source.mean(axis=(0, 1)), atol=0.05)


def test_inf_pose_kept_but_flagged(scannet_dir: Path):
    """A frame whose pose file holds inf is kept with pose_valid False."""
    ds = datasets.open(scannet_dir)
    frame = ds[1]
    assert not frame.pose_valid and frame.world_from_camera is None and frame.color.shape == (12, 16, 3)
    assert ds.has_poses and ds[0].pose_valid


def test_missing_intrinsics_file(scannet_dir: Path):
    """A missing intrinsic_depth.txt is named."""
    (scannet_dir / "intrinsic" / "intrinsic_depth.txt").unlink()
    with pytest.raises(DatasetFileNotFoundError, match="intrinsic_depth.txt"):
        datasets.open(scannet_dir)


def test_bad_intrinsics_file(scannet_dir: Path):
    """An intrinsics file that is not a 3x3/4x4 matrix is named."""
    (scannet_dir / "intrinsic" / "intrinsic_depth.txt").write_text("1 2\n3 4\n")
    with pytest.raises(DatasetError, match="intrinsic_depth.txt: expected a finite 3x3 or 4x4"):
        datasets.open(scannet_dir)


def test_count_mismatch(scannet_dir: Path):
    """A missing pose file is reported with the per-folder counts."""
    (scannet_dir / "pose" / "2.txt").unlink()
    with pytest.raises(DatasetError, match="frame counts differ"):
        datasets.open(scannet_dir)


def test_non_rigid_pose(scannet_dir: Path):
    """A scaled pose is rejected, naming the pose file."""
    write_matrix(scannet_dir / "pose" / "0.txt", np.diag([2.0, 2.0, 2.0, 1.0]))
    with pytest.raises(DatasetError, match=r"0.txt: pose: rotation part .* not orthonormal"):
        datasets.open(scannet_dir)


def test_color_of_other_aspect_ratio(scannet_dir: Path):
    """A color image whose aspect ratio differs from the depth's cannot be registered to it."""
    write_rgb(scannet_dir / "color" / "1.jpg", color_image(1, 32, 32))
    with pytest.raises(DatasetError, match="1.jpg: color is 32x32"):
        datasets.open(scannet_dir)[1]


def test_nyu40_table_maps_label_ids(tmp_path):
    """With scannetv2-labels.combined.tsv beside the scene, label-filt ids become NYU40 ids (41 classes,
    names from the table); ids the table lacks become unlabeled."""
    import numpy as np

    from neds_slam.datasets.image_io import write_labels
    from neds_slam.datasets.scannet import ScanNetDataset
    from tests.neds_slam.datasets.dataset_fixtures import make_scannet

    root = make_scannet(tmp_path / "scene0000_00", frames=2)
    for i in range(2):  # labels at the color size (32x24), read at the depth size (16x12)
        labels = np.zeros((24, 32), np.int64)
        labels[:, :10], labels[:, 10:20], labels[:, 20:] = 1, 5, 999
        write_labels(root / "label-filt" / f"{i}.png", labels)
    (tmp_path / "scannetv2-labels.combined.tsv").write_text(
        "id\traw_category\tcategory\tcount\tnyu40id\teigen13id\tnyu40class\n"
        "1\twall\twall\t8277\t1\t12\twall\n5\tchair\tchair\t4474\t5\t4\tchair\n")
    dataset = ScanNetDataset(root)
    assert dataset.num_classes == 41 and dataset.class_names[5] == "chair"
    frame = dataset[0]
    assert set(np.unique(frame.semantics).tolist()) == {0, 1, 5}
