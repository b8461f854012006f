"""Image reading/writing checks and the resampling/intrinsics conventions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from tests.neds_slam.datasets.dataset_fixtures import color_image, write_gray, write_rgb

from neds_slam.datasets import DatasetError, DatasetFileNotFoundError
from neds_slam.datasets.image_io import (
    read_color, read_depth_raw, read_labels, resize_nearest, scale_intrinsics, write_color, write_depth, write_labels,
)


def test_color_round_trip_png(tmp_path: Path):
    """A PNG written from RGB uint8 reads back as the same values / 255, in RGB order."""
    write_rgb(tmp_path / "c.png", color_image(3, 8, 6))
    np.testing.assert_allclose(read_color(tmp_path / "c.png"), color_image(3, 8, 6) / 255.0, atol=1e-7)


def test_jpeg_high_quality(tmp_path: Path):
    """write_color's JPEG (quality 98, 4:4:4) stays within a few levels of a smooth image."""
    u, v = np.meshgrid(np.linspace(0, 1, 32), np.linspace(0, 1, 24))
    image = np.stack([u, v, 0.5 * (u + v)], axis=-1).astype(np.float32)
    write_color(tmp_path / "c.jpg", image)
    assert np.abs(read_color(tmp_path / "c.jpg") - image).max() < 4 / 255


def test_depth_and_labels_round_trip(tmp_path: Path):
    """Depth stored at a scale and 16-bit labels read back exactly; out-of-range depth becomes 0."""
    depth = np.array([[0.0, 1.0], [2.5, 20.0]], np.float32)
    write_depth(tmp_path / "d.png", depth, 6553.5)
    np.testing.assert_array_equal(read_depth_raw(tmp_path / "d.png"), [[0, 6554], [16384, 0]])
    labels = np.array([[0, 1], [300, 65535]])
    write_labels(tmp_path / "l.png", labels)
    np.testing.assert_array_equal(read_labels(tmp_path / "l.png"), labels)


def test_missing_file(tmp_path: Path):
    """A missing image is a FileNotFoundError naming it."""
    with pytest.raises(DatasetFileNotFoundError, match="nope.png"):
        read_color(tmp_path / "nope.png")
    assert issubclass(DatasetFileNotFoundError, FileNotFoundError) and issubclass(DatasetError, ValueError)


def test_truncated_jpeg(tmp_path: Path):
    """A JPEG cut short is rejected even though OpenCV would decode part of it."""
    write_color(tmp_path / "c.jpg", np.full((16, 16, 3), 0.5, np.float32))
    data = (tmp_path / "c.jpg").read_bytes()
    (tmp_path / "c.jpg").write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match="c.jpg: JPEG file is truncated"):
        read_color(tmp_path / "c.jpg")


def test_corrupt_jpeg_with_an_end_marker_is_rejected(tmp_path: Path, capfd):
    """Zeroed bytes in the middle of a complete JPEG: libjpeg decodes garbage with only a warning on stderr;
    the reader turns that warning into an error naming the file (and the warning does not leak)."""
    rng = np.random.default_rng(0)
    write_color(tmp_path / "c.jpg", rng.random((64, 64, 3)).astype(np.float32))
    data = bytearray((tmp_path / "c.jpg").read_bytes())
    data[len(data) // 3: len(data) // 3 + 600] = bytes(600)
    (tmp_path / "c.jpg").write_bytes(bytes(data))
    with pytest.raises(DatasetError, match=r"c.jpg: corrupt JPEG data \(the decoder says: Corrupt JPEG data"):
        read_color(tmp_path / "c.jpg")
    assert "Corrupt JPEG" not in capfd.readouterr().err
    write_color(tmp_path / "ok.jpg", rng.random((64, 64, 3)).astype(np.float32))
    assert read_color(tmp_path / "ok.jpg").shape == (64, 64, 3)


def test_garbage_and_empty_files(tmp_path: Path):
    """A file that is not an image, or is empty, is rejected naming it."""
    (tmp_path / "x.png").write_bytes(b"not an image at all")
    with pytest.raises(DatasetError, match="x.png: not a readable image"):
        read_depth_raw(tmp_path / "x.png")
    (tmp_path / "e.png").write_bytes(b"")
    with pytest.raises(DatasetError, match="e.png: image file is empty"):
        read_color(tmp_path / "e.png")


def test_wrong_kinds(tmp_path: Path):
    """A 3-channel depth, a 1-channel color and an 8-bit depth are each rejected."""
    write_rgb(tmp_path / "rgb.png", color_image(0, 4, 4))
    write_gray(tmp_path / "gray8.png", np.zeros((4, 4), np.uint8))
    with pytest.raises(DatasetError, match="one channel"):
        read_depth_raw(tmp_path / "rgb.png")
    with pytest.raises(DatasetError, match="3 or 4 channels"):
        read_color(tmp_path / "gray8.png")
    with pytest.raises(DatasetError, match="16-bit"):
        read_depth_raw(tmp_path / "gray8.png")


def test_nearest_resize_picks_block_pixels():
    """Halving picks pixel (2v + 1, 2u + 1) of each 2x2 block: values are copied, never blended."""
    image = np.arange(24).reshape(4, 6)
    np.testing.assert_array_equal(resize_nearest(image, 3, 2), image[1::2, 1::2])


def test_scale_intrinsics_keeps_rays():
    """A pixel centre of the half-size image sees the same ray as the matching point of the full image."""
    K = np.array([[100.0, 0, 39.5], [0, 90.0, 29.5], [0, 0, 1]])
    K_half = scale_intrinsics(K, (80, 60), (40, 30))
    u_half, v_half = 7.0, 11.0
    u_full, v_full = (u_half + 0.5) * 2 - 0.5, (v_half + 0.5) * 2 - 0.5
    ray_half = np.linalg.inv(K_half) @ [u_half, v_half, 1]
    ray_full = np.linalg.inv(K) @ [u_full, v_full, 1]
    np.testing.assert_allclose(ray_half, ray_full, atol=1e-12)
    np.testing.assert_allclose(K_half[:2, 2], [19.5, 14.5])


def test_dataset_errors_survive_pickling():
    """Errors cross to the parent of an ablation's worker processes by pickling; they keep class, path and
    message (the default pickling of these classes failed)."""
    import pickle

    for error in (DatasetError(Path("/a/b.png"), "PNG file is truncated"), DatasetFileNotFoundError(Path("/a/c"), "not found"),
                  DatasetError(None, "dataset.stride: must be >= 1, got 0")):
        again = pickle.loads(pickle.dumps(error))
        assert type(again) is type(error) and str(again) == str(error) and again.path == error.path
