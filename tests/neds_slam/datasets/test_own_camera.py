"""Own-camera loader: camera.yaml, matching names, optional TUM groundtruth and labels, bad input."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from tests.neds_slam.datasets.dataset_fixtures import NAMES, color_image, depth_raw, label_image, make_own, pose, write_camera

import neds_slam.datasets as datasets
from neds_slam.datasets import DatasetError, DatasetFileNotFoundError
from neds_slam.evaluation.trajectory_io import write_tum

def test_frames_and_camera(tmp_path: Path):
    """Frames use camera.yaml's intrinsics and depth scale; timestamps come from numeric names."""
    ds = datasets.open(make_own(tmp_path / "cam"))
    assert ds.layout == "own" and len(ds) == 3 and not ds.has_poses and not ds.has_semantics
    np.testing.assert_allclose(ds.K, [[20, 0, 7.5], [0, 20, 5.5], [0, 0, 1]])
    frame = ds[1]
    assert frame.timestamp == pytest.approx(1700000000.5)
    np.testing.assert_allclose(frame.color, color_image(1, 16, 12) / 255.0, atol=1e-6)
    np.testing.assert_allclose(frame.depth, depth_raw(1, 16, 12) / 1000.0, rtol=1e-6)
    assert frame.world_from_camera is None and not frame.pose_valid


def test_saturated_depth_is_invalid_and_makes_no_gaussians(tmp_path: Path):
    """A 65535 region (7-Scenes' "no measurement") reads as depth 0, and densification puts nothing there."""
    import torch

    from neds_slam.configs import MapConfig
    from neds_slam.slam.map.densify import initialise_map
    from neds_slam.slam.map.gaussian_map import GaussianMap
    from tests.neds_slam.datasets.dataset_fixtures import write_gray

    root = make_own(tmp_path / "cam")
    raw = depth_raw(1, 16, 12).copy()
    raw[2:6, 3:9] = 65535
    write_gray(root / "depth" / f"{NAMES[1]}.png", raw)
    for downscale in (1.0, 2.0):
        frame = datasets.open(root, datasets.DatasetConfig(downscale=downscale))[1]
        assert frame.depth.max() < 65.0
        if downscale == 1.0:
            assert np.all(frame.depth[2:6, 3:9] == 0) and np.all(frame.depth[6:] > 0)
    ds = datasets.open(root)
    frame = ds[1]
    gmap = GaussianMap()
    initialise_map(gmap, torch.from_numpy(frame.color), torch.from_numpy(frame.depth),
                   torch.tensor(ds.K, dtype=torch.float32), torch.eye(4), MapConfig())
    assert gmap.num_gaussians == int((frame.depth > 0).sum()) == 16 * 12 - 4 * 6 - 1  # and the fixture's one 0
    assert float(gmap.means[:, 2].max()) < 65.0


def test_groundtruth_and_semantics(tmp_path: Path):
    """groundtruth.txt gives one pose and timestamp per frame in order; semantic/ gives labels."""
    ds = datasets.open(make_own(tmp_path / "cam", groundtruth=True, semantic=True))
    frame = ds[2]
    assert ds.has_poses and ds.has_semantics and frame.timestamp == 7.0
    np.testing.assert_allclose(frame.world_from_camera, pose(2), atol=1e-8)
    np.testing.assert_array_equal(frame.semantics, label_image(2, 16, 12))


def test_missing_camera_yaml(tmp_path: Path):
    """A missing camera.yaml is named."""
    root = make_own(tmp_path / "cam")
    (root / "camera.yaml").unlink()
    with pytest.raises(DatasetFileNotFoundError, match="camera.yaml"):
        datasets.open(root, datasets.DatasetConfig(type="own"))


def test_camera_yaml_missing_keys(tmp_path: Path):
    """camera.yaml without fy and depth_scale lists exactly the missing keys."""
    root = make_own(tmp_path / "cam")
    write_camera(root / "camera.yaml", 16, 12, fy=None, depth_scale=None)
    with pytest.raises(DatasetError, match="camera.yaml: missing keys: fy, depth_scale"):
        datasets.open(root)


def test_camera_yaml_bad_value(tmp_path: Path):
    """A non-numeric intrinsic is rejected."""
    root = make_own(tmp_path / "cam")
    write_camera(root / "camera.yaml", 16, 12, fx="wide")
    with pytest.raises(DatasetError, match="camera.yaml: fx: expected a finite number"):
        datasets.open(root)


def test_mismatched_names(tmp_path: Path):
    """A depth image whose name does not match the color image is reported."""
    root = make_own(tmp_path / "cam")
    (root / "depth" / f"{NAMES[1]}.png").rename(root / "depth" / "1700000000.600.png")
    with pytest.raises(DatasetError, match="does not match color file"):
        datasets.open(root)


def test_groundtruth_count_mismatch(tmp_path: Path):
    """groundtruth.txt must have one line per frame."""
    root = make_own(tmp_path / "cam")
    write_tum(root / "groundtruth.txt", np.array([5.0, 6.0]), np.stack([pose(0), pose(1)]))
    with pytest.raises(DatasetError, match="2 poses for 3 frames"):
        datasets.open(root)


def test_size_differs_from_camera_yaml(tmp_path: Path):
    """Images of another size than camera.yaml states fail when read."""
    root = make_own(tmp_path / "cam")
    write_camera(root / "camera.yaml", 20, 12)
    with pytest.raises(DatasetError, match="color is 16x12, expected 20x12"):
        datasets.open(root)[0]


def test_empty_rgb_folder(tmp_path: Path):
    """An rgb/ folder without images is an empty sequence."""
    (tmp_path / "cam" / "rgb").mkdir(parents=True)
    (tmp_path / "cam" / "depth").mkdir()
    write_camera(tmp_path / "cam" / "camera.yaml", 16, 12)
    with pytest.raises(DatasetError, match="empty sequence"):
        datasets.open(tmp_path / "cam")


@pytest.mark.parametrize("key, value", [("cx", 5000.0), ("cy", -3.0), ("cx", 15.6)])
def test_a_principal_point_off_the_image_is_refused(tmp_path: Path, key, value):
    """cx 5000 for a 48 px image ran; a principal point beyond the image's edge (-0.5 .. size - 0.5) is
    refused, naming camera.yaml and the key."""
    root = make_own(tmp_path / "cam")
    write_camera(root / "camera.yaml", 16, 12, **{key: value})
    with pytest.raises(DatasetError, match=rf"camera.yaml: {key}: {value:g} lies outside the image"):
        datasets.open(root)


def test_a_principal_point_override_off_the_image_names_the_config_key(tmp_path: Path):
    """dataset.cx set by a run config is refused naming dataset.cx; one on the edge is accepted."""
    from neds_slam.datasets import DatasetConfig

    root = make_own(tmp_path / "cam")
    with pytest.raises(DatasetError, match=r"^dataset.cx: 500 lies outside the image \(16 px width"):
        datasets.open(root, DatasetConfig(cx=500.0))
    assert datasets.open(root, DatasetConfig(cx=15.5, cy=-0.5)).K[0, 2] == 15.5


def test_depth_units_off_by_a_thousand_are_warned_about(tmp_path: Path, capsys):
    """`depth_scale: 1` on millimetre PNGs ran with depths in kilometres and no word; the run now warns
    (and goes on), and says nothing for plausible depths."""
    from neds_slam.datasets import DatasetConfig
    from neds_slam.run.pipeline import warn_on_depth_units

    root = make_own(tmp_path / "cam")
    warn_on_depth_units(datasets.open(root))
    assert capsys.readouterr().err == ""
    warn_on_depth_units(datasets.open(root, DatasetConfig(depth_scale=1.0)))
    err = capsys.readouterr().err
    assert err.startswith("warning: ") and "median depth of frame 0" in err and "dataset.depth_scale" in err


@pytest.mark.parametrize("key, match", [("colr", "color"), ("depth_scal", "depth_scale"), ("distortion", None)])
def test_an_unknown_camera_yaml_key_is_refused_with_the_close_match(tmp_path: Path, key, match):
    """A misspelt `colr:` block was dropped (the colour camera not applied), as was any unknown key; now
    one line names camera.yaml, the key, the close match and the known keys."""
    root = make_own(tmp_path / "cam")
    write_camera(root / "camera.yaml", 16, 12, **{key: {"fx": 20.0} if key == "colr" else 1.0})
    with pytest.raises(DatasetError) as error:
        datasets.open(root)
    message = str(error.value)
    assert message.startswith(f"{root / 'camera.yaml'}: unknown key {key!r} (")
    assert (f"did you mean {match!r}?" in message) == (match is not None) and "known: color, cx" in message


def test_an_unknown_key_in_the_color_block_names_the_block(tmp_path: Path):
    """`color: {colr_fx: ...}` is refused as `color.colr_fx`, suggesting nothing it does not resemble."""
    root = make_own(tmp_path / "cam")
    write_camera(root / "camera.yaml", 16, 12, color={"fx": 20.0, "fy": 20.0, "cx": 7.5, "cy": 5.5, "f_x": 3})
    with pytest.raises(DatasetError, match=r"camera.yaml: unknown key 'color.f_x' \(did you mean 'fx'\? known at "
                                           r"color: cx, cy, fx, fy, height, rotation, translation_m, width\)"):
        datasets.open(root)


@pytest.mark.parametrize("key, value, allowed", [("fx", 1e30, "(0, 1000000]"), ("depth_scale", 1e12, "(0, 1000000]"),
                                                 ("width", 100000, "[1, 16384]"), ("fy", 0.0, "(0, 1000000]")])
def test_an_absurd_camera_value_is_out_of_range_with_the_range(tmp_path: Path, key, value, allowed):
    """`fx: 1e30` (read as a string by YAML 1.1) was "not finite"; now it is out of range, naming the range."""
    root = make_own(tmp_path / "cam")
    sizes = {"width": 16, "height": 12}
    changes = {key: value} if key not in sizes else {}
    sizes.update({key: value} if key in sizes else {})
    write_camera(root / "camera.yaml", sizes["width"], sizes["height"], **changes)
    with pytest.raises(DatasetError, match=re.escape(f"camera.yaml: {key}: {value!r} is out of range; allowed: {allowed}")):
        datasets.open(root)


def test_fx_written_1e30_is_out_of_range(tmp_path: Path):
    """The issue's spelling, `fx: 1e30` in the file itself: a float out of range, not 'not finite'."""
    root = make_own(tmp_path / "cam")
    write_camera(root / "camera.yaml", 16, 12)
    text = (root / "camera.yaml").read_text()
    (root / "camera.yaml").write_text("\n".join("fx: 1e30" if line.startswith("fx:") else line for line in text.splitlines()))
    with pytest.raises(DatasetError, match=r"camera.yaml: fx: 1e\+30 is out of range; allowed: \(0, 1000000\]"):
        datasets.open(root)


@pytest.mark.parametrize("changes, message", [({"fx": 1e30}, "dataset.fx: 1e+30 is out of range; allowed: (0, 1000000]"),
                                              ({"depth_scale": 1e9}, "dataset.depth_scale: 1000000000.0 is out of range"),
                                              ({"color_camera": {"fx": 1e7, "fy": 20.0, "cx": 7.5, "cy": 5.5}},
                                               "dataset.color_camera.fx: 10000000.0 is out of range")])
def test_absurd_camera_overrides_in_a_config_are_out_of_range(changes, message):
    """dataset.fx, dataset.depth_scale and a colour camera's fx share camera.yaml's ranges."""
    from neds_slam.configs import load_config

    with pytest.raises(DatasetError, match=re.escape(message)):
        load_config("ci", overrides={"dataset": changes})


def test_an_empty_color_block_is_refused_not_taken_as_no_colour_camera(tmp_path: Path):
    """`color:` with nothing under it was read as no colour camera (the run went on unregistered); it is an
    empty block, refused in one line naming it."""
    root = make_own(tmp_path / "cam")
    camera = root / "camera.yaml"
    camera.write_text(camera.read_text() + "color:\n")
    with pytest.raises(DatasetError, match=r"camera.yaml: color: the block is empty; give its fx, fy, cx, cy"):
        datasets.open(root)
