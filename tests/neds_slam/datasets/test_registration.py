"""Colour registered to the depth camera, the camera.yaml `color:` block, and the colour camera's estimate
from the frames alone, on a scene ray-cast exactly for both cameras."""

import numpy as np
import pytest
import yaml

from neds_slam import datasets
from neds_slam.datasets import DatasetConfig, DatasetError
from neds_slam.datasets.color_calibration import estimate_color_camera
from neds_slam.datasets.registration import ColorCameraConfig, register_color_to_depth, sample_bilinear

from tests.neds_slam.datasets.dataset_fixtures import write_gray, write_rgb
from neds_slam.datasets.image_io import resize_area

from tests.neds_slam.datasets.two_camera_scene import COLOR_CAMERA, DEPTH_K, HEIGHT, WIDTH, frame_pair, frame_with_ids


def _wrong_fraction(color: np.ndarray, truth: np.ndarray) -> float:
    return float((np.abs(color - truth).max(axis=-1) > 0.1).mean())


def test_registered_colour_is_what_the_depth_camera_would_see():
    color, depth, truth = frame_pair(0)
    registered, _ = register_color_to_depth(color, None, depth, DEPTH_K, COLOR_CAMERA)
    assert registered.shape == (HEIGHT, WIDTH, 3) and registered.dtype == np.float32
    # Left wrong: outlines (a pixel's width of bilinear mixing) and the wall the colour camera can't see
    # behind a box's side.
    assert _wrong_fraction(registered, truth) < 0.04
    assert _wrong_fraction(color, truth) > 0.3


def test_labels_are_registered_like_the_colour_without_mixing_classes():
    """The colour camera's surface ids, registered, are the depth camera's own ids on 99 % of the pixels;
    as they are, 6 % name another surface (the boxes' outlines moved)."""
    color, depth, _, ids, truth_ids = frame_with_ids(1)
    _, registered = register_color_to_depth(color, ids, depth, DEPTH_K, COLOR_CAMERA)
    assert registered.dtype == np.int64
    assert float((registered != truth_ids).mean()) < 0.02
    assert float((ids != truth_ids).mean()) > 0.05


def test_colour_of_another_size_than_the_depth_is_registered():
    """A colour camera at twice the depth camera's resolution (its K doubled about the pixel edge)."""
    K = COLOR_CAMERA.K
    larger = ColorCameraConfig(fx=2 * K[0, 0], fy=2 * K[1, 1], cx=(K[0, 2] + 0.5) * 2 - 0.5, cy=(K[1, 2] + 0.5) * 2 - 0.5,
                               width=2 * WIDTH, height=2 * HEIGHT, translation_m=COLOR_CAMERA.translation_m)
    color, depth, truth = frame_pair(0, larger)
    assert color.shape == (2 * HEIGHT, 2 * WIDTH, 3)
    registered, _ = register_color_to_depth(color, None, depth, DEPTH_K, larger)
    assert registered.shape == (HEIGHT, WIDTH, 3)
    assert _wrong_fraction(registered, truth) < 0.04


def test_bilinear_sampling_hits_pixel_centres_and_clamps_outside():
    image = np.arange(12, dtype=np.float32).reshape(3, 4, 1)
    u = np.array([[0.0, 1.5, 3.0, -5.0]], dtype=np.float32)
    v = np.array([[0.0, 0.5, 2.0, 9.0]], dtype=np.float32)
    assert sample_bilinear(image, u, v)[0, :, 0].tolist() == [0.0, 3.5, 11.0, 8.0]


def _write_two_camera_folder(root, frames=6, color_block=None):
    for i in range(frames):
        color, depth, _ = frame_pair(i)
        write_rgb(root / "rgb" / f"{i:04d}.png", np.round(color * 255).astype(np.uint8))
        write_gray(root / "depth" / f"{i:04d}.png", np.round(depth * 1000).astype(np.uint16))
    camera = {"fx": float(DEPTH_K[0, 0]), "fy": float(DEPTH_K[1, 1]), "cx": float(DEPTH_K[0, 2]),
              "cy": float(DEPTH_K[1, 2]), "width": WIDTH, "height": HEIGHT, "depth_scale": 1000.0}
    if color_block is not None:
        camera["color"] = color_block
    (root / "camera.yaml").write_text(yaml.safe_dump(camera))
    return root


def test_camera_yaml_color_block_registers_on_loading(tmp_path):
    block = {"fx": 135.0, "fy": 136.0, "cx": 81.0, "cy": 58.0, "translation_m": [-0.025, 0.0, 0.0]}
    ds = datasets.open(_write_two_camera_folder(tmp_path / "cam", frames=2, color_block=block))
    assert ds.color_camera == COLOR_CAMERA
    _, _, truth = frame_pair(0)
    assert _wrong_fraction(ds[0].color, truth) < 0.05
    raw = datasets.open(tmp_path / "cam", DatasetConfig(color_camera=ColorCameraConfig(fx=150.0, fy=150.0, cx=79.5, cy=59.5)))
    assert _wrong_fraction(raw[0].color, truth) > 0.3  # the run's dataset.color_camera wins over camera.yaml's
    half = datasets.open(tmp_path / "cam", DatasetConfig(downscale=2.0))[0].color
    assert half.shape == (HEIGHT // 2, WIDTH // 2, 3)
    # Registered at the native size, then downscaled: the downscaled truth.
    assert _wrong_fraction(half, resize_area(truth, WIDTH // 2, HEIGHT // 2)) < 0.08


@pytest.mark.parametrize("block, message", [
    ({"fx": 135.0, "fy": 136.0, "cx": 81.0}, "missing keys cy"),
    ({"fx": 135.0, "fy": 136.0, "cx": 81.0, "cy": 58.0, "baseline": 0.02}, "unknown key 'color.baseline'"),
    ({"fx": -1.0, "fy": 136.0, "cx": 81.0, "cy": 58.0}, "color.fx: must be positive"),
    ({"fx": 135.0, "fy": 136.0, "cx": 81.0, "cy": 58.0, "rotation": [1, 0, 0, 0, 2, 0, 0, 0, 1]}, "not a rotation"),
    ({"fx": 135.0, "fy": 136.0, "cx": 81.0, "cy": 58.0, "translation_m": "2 cm"}, "list of numbers"),
])
def test_bad_color_block_names_the_file_and_key(tmp_path, block, message):
    root = _write_two_camera_folder(tmp_path / "cam", frames=1, color_block=block)
    with pytest.raises(DatasetError, match=message) as error:
        datasets.open(root)
    assert "camera.yaml" in str(error.value)


def test_colour_of_another_size_than_the_colour_camera_is_an_error(tmp_path):
    root = _write_two_camera_folder(tmp_path / "cam", frames=1)
    ds = datasets.open(root, DatasetConfig(color_camera=ColorCameraConfig(fx=135.0, fy=136.0, cx=81.0, cy=58.0,
                                                                          width=320, height=240)))
    with pytest.raises(DatasetError, match=r"expected 320x240 \(by dataset.color_camera\)"):
        ds[0]


def test_the_colour_camera_is_estimated_from_the_frames(tmp_path):
    ds = datasets.open(_write_two_camera_folder(tmp_path / "cam", frames=6))
    result = estimate_color_camera(ds, frames=6)
    camera = result.camera
    assert camera.fx == pytest.approx(COLOR_CAMERA.fx, rel=0.02) and camera.fy == pytest.approx(COLOR_CAMERA.fy, rel=0.02)
    assert camera.cx == pytest.approx(COLOR_CAMERA.cx, abs=1.5) and camera.cy == pytest.approx(COLOR_CAMERA.cy, abs=1.5)
    assert camera.translation_m[0] == pytest.approx(COLOR_CAMERA.translation_m[0], abs=0.01)
    assert result.gain > 1.5 and result.frames == 6


def test_the_estimate_at_a_working_size_below_the_native_converts_back(tmp_path, monkeypatch):
    """With the working width at half the frames' (as 640 x 480 frames are worked on at 320), the estimate
    comes back at the native size: pixel centres, focal lengths and the baseline's parallax converted."""
    from neds_slam.datasets import color_calibration

    monkeypatch.setattr(color_calibration, "WORKING_WIDTH", WIDTH // 2)
    ds = datasets.open(_write_two_camera_folder(tmp_path / "cam", frames=6))
    camera = estimate_color_camera(ds, frames=6).camera
    assert camera.fx == pytest.approx(COLOR_CAMERA.fx, rel=0.02) and camera.fy == pytest.approx(COLOR_CAMERA.fy, rel=0.02)
    assert camera.cx == pytest.approx(COLOR_CAMERA.cx, abs=1.5) and camera.cy == pytest.approx(COLOR_CAMERA.cy, abs=1.5)
    # At 80 x 60 the 2.5 cm baseline's parallax is 0.6 px: the score ranks a camera at -1.3 cm 0.1 % above
    # the true one, so only its sign and size are determined here (at the native size: within 1 cm, above).
    assert camera.translation_m[0] == pytest.approx(COLOR_CAMERA.translation_m[0], abs=0.015)


def test_estimating_needs_the_native_size_and_unregistered_colour(tmp_path):
    root = _write_two_camera_folder(tmp_path / "cam", frames=1)
    with pytest.raises(DatasetError, match="native size"):
        estimate_color_camera(datasets.open(root, DatasetConfig(downscale=2.0)))
    with pytest.raises(DatasetError, match=r"registered already \(by dataset.color_camera\)"):
        estimate_color_camera(datasets.open(root, DatasetConfig(color_camera=COLOR_CAMERA)))


def test_a_run_config_color_camera_without_a_required_key_names_it(tmp_path):
    from neds_slam.configs import ConfigError, load_config

    path = tmp_path / "run.yaml"
    path.write_text("base: tum\ndataset:\n  color_camera: {fx: 500.0}\n")
    with pytest.raises(ConfigError, match=r"dataset.color_camera.fy: missing"):
        load_config(path)


def test_scannet_refuses_a_color_camera(tmp_path):
    from tests.neds_slam.datasets.dataset_fixtures import make_scannet

    root = make_scannet(tmp_path / "scene0000_00")
    with pytest.raises(DatasetError, match="dataset.color_camera: not supported for ScanNet"):
        datasets.open(root, DatasetConfig(color_camera=COLOR_CAMERA))


def test_calibrate_color_command_prints_a_block_that_loads(tmp_path, capsys):
    from neds_slam.cli import main

    root = _write_two_camera_folder(tmp_path / "cam", frames=6)
    assert main(["calibrate-color", str(root), "--count", "6"]) == 0
    printed = capsys.readouterr().out
    camera_yaml = yaml.safe_load(printed.split("# camera.yaml (own-camera layout):")[1].split("# or,")[0])
    config = yaml.safe_load(printed.split("in a run config:")[1])
    assert camera_yaml["color"] == config["dataset"]["color_camera"]
    written = yaml.safe_load((root / "camera.yaml").read_text())
    written["color"] = camera_yaml["color"]
    (root / "camera.yaml").write_text(yaml.safe_dump(written))
    _, _, truth = frame_pair(0)
    assert _wrong_fraction(datasets.open(root)[0].color, truth) < 0.05


def test_calibrate_color_estimates_afresh_over_a_color_block(tmp_path, capsys):
    from neds_slam.cli import main

    wrong = {"fx": 150.0, "fy": 150.0, "cx": 79.5, "cy": 59.5}
    root = _write_two_camera_folder(tmp_path / "cam", frames=6, color_block=wrong)
    assert main(["calibrate-color", str(root), "--count", "6"]) == 0
    printed = capsys.readouterr().out
    assert "ignoring" in printed and "camera.yaml's color: block" in printed
    block = yaml.safe_load(printed.split("# camera.yaml (own-camera layout):")[1].split("# or,")[0])["color"]
    assert block["fx"] == pytest.approx(COLOR_CAMERA.fx, rel=0.02)


def test_calibrate_color_declines_colour_that_is_registered_already(tmp_path, capsys):
    from neds_slam.cli import main

    root = tmp_path / "cam"
    _write_two_camera_folder(root, frames=4)
    for i in range(4):  # replace the colour with what the depth camera sees: registered already
        _, _, truth = frame_pair(i)
        write_rgb(root / "rgb" / f"{i:04d}.png", np.round(truth * 255).astype(np.uint8))
    assert main(["calibrate-color", str(root), "--count", "4"]) == 1
    assert "registered already" in capsys.readouterr().out


@pytest.mark.parametrize("width, height", [(48, 36), (160, 120)])
def test_calibrate_color_finds_no_gain_on_the_registered_synthetic_room(tmp_path, capsys, width, height):
    """The issue's case: the synthetic room's colour is registered; the search used to report 1.45x / 5.01x
    and a camera 24 cm / 1.5 m off. Now it exits 1 with one 'no gain' line and prints no camera."""
    from neds_slam.cli import main

    root = tmp_path / "room"
    assert main(["synth", str(root), "--frames", "12", "--width", str(width), "--height", str(height)]) == 0
    capsys.readouterr()
    assert main(["calibrate-color", str(root)]) == 1
    printed = capsys.readouterr().out
    assert "# no gain: " in printed and "registered already" in printed
    assert "color:" not in printed and "translation_m" not in printed


def test_the_search_stays_within_the_cameras_of_one_device():
    """Every candidate outside PLAUSIBLE is refused (a negative focal length, a 1.5 m baseline, a 20 %
    aspect change), and the near-identity box is much smaller than the plausible one."""
    from neds_slam.datasets.color_calibration import NEAR_IDENTITY, PLAUSIBLE

    K = np.array([[80.0, 0.0, 79.5], [0.0, 80.0, 59.5], [0.0, 0.0, 1.0]])
    size = (160, 120)
    assert PLAUSIBLE.contains((0.9, 0.9, 79.5, 59.5, -0.025 * 72.0), K, size)
    assert not PLAUSIBLE.contains((-0.01, 0.3, 26.0, 4.6, 5.7), K, size)
    assert not PLAUSIBLE.contains((1.0, 1.0, 79.5, 59.5, 1.5 * 80.0), K, size)
    assert not PLAUSIBLE.contains((1.03, 0.85, 79.5, 59.5, 0.0), K, size)
    assert not PLAUSIBLE.contains((1.0, 1.0, 79.5 - 14.0, 59.5, 0.0), K, size)
    assert NEAR_IDENTITY.contains((1.0, 1.0, 81.0, 58.0, 0.0), K, size)
    assert not NEAR_IDENTITY.contains((1.0, 1.0, 82.0, 59.5, 0.0), K, size)


def test_calibrate_color_frames_is_a_range_and_a_bare_number_is_refused(tmp_path, capsys):
    """--frames A:B:S picks the part of the sequence (as `run` does) and --count how many of it are used; a
    bare number, which once meant the count, is one line naming both options, not a silent start frame."""
    from neds_slam.cli import main

    root = _write_two_camera_folder(tmp_path / "cam", frames=6)
    assert main(["calibrate-color", str(root), "--frames", "2:6:1", "--count", "3"]) == 0
    assert "3 frames" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["calibrate-color", str(root), "--frames", "6"])
    error = capsys.readouterr().err
    assert "--frames" in error and "--count N" in error


def test_the_colour_pixels_keep_the_depth_cameras_aspect_unless_freed(tmp_path):
    """By default fx_c / fy_c is the depth camera's fx / fy (one scale estimated); with free_aspect the two
    are searched apart and still land near the true camera."""
    ds = datasets.open(_write_two_camera_folder(tmp_path / "cam", frames=6))
    square = estimate_color_camera(ds, frames=6).camera
    assert square.fx / square.fy == pytest.approx(float(DEPTH_K[0, 0] / DEPTH_K[1, 1]), rel=1e-3)
    free = estimate_color_camera(ds, frames=6, free_aspect=True).camera
    assert free.fx == pytest.approx(COLOR_CAMERA.fx, rel=0.02) and free.fy == pytest.approx(COLOR_CAMERA.fy, rel=0.02)
