"""The viewer's arrays: covariances, subsets, camera poses, colourings and legends (numpy only, no viser)."""

import numpy as np
import pytest
import torch

from neds_slam.export.splats import GaussianSplats
from neds_slam.viewer.scene import (camera_pose, class_colors, class_legend, depth_colors, overview_camera,
                                    side_by_side, splat_arrays)


def _splats(n=6, seed=0):
    g = torch.Generator().manual_seed(seed)
    quats = torch.randn(n, 4, generator=g)
    return GaussianSplats(means=torch.randn(n, 3, generator=g), log_scales=torch.log(torch.rand(n, 3, generator=g) + 0.05),
                          quats=quats, opacity_logits=torch.randn(n, generator=g), colors=torch.rand(n, 3, generator=g) * 1.4)


def test_covariances_are_r_diag_s2_rt_and_colours_are_clamped():
    splats = _splats()
    arrays, keep = splat_arrays(splats)
    assert arrays.count == 6 and keep.tolist() == list(range(6))
    q = splats.unit_quats[2].double()
    w, x, y, z = q.tolist()
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    expected = rotation @ np.diag(splats.scales[2].double().numpy() ** 2) @ rotation.T
    assert np.allclose(arrays.covariances[2], expected, atol=1e-6)
    assert arrays.rgbs.max() <= 1.0 and arrays.opacities.shape == (6, 1)
    assert np.allclose(arrays.opacities[:, 0], torch.sigmoid(splats.opacity_logits).numpy(), atol=1e-6)


def test_isotropic_map_gives_r2_identity():
    splats = _splats()
    splats = GaussianSplats(splats.means, torch.full((6, 3), np.log(0.02)), torch.tensor([[1.0, 0, 0, 0]] * 6),
                            splats.opacity_logits, splats.colors)
    arrays, _ = splat_arrays(splats)
    assert np.allclose(arrays.covariances, np.eye(3) * 0.02 ** 2, atol=1e-9)


def test_subset_is_seeded_and_keeps_the_colourings_aligned():
    splats = _splats(n=50)
    rgbs = np.linspace(0, 1, 150, dtype=np.float32).reshape(50, 3)
    arrays, keep = splat_arrays(splats, max_count=10, rgbs=rgbs)
    again, keep_again = splat_arrays(splats, max_count=10, rgbs=rgbs)
    assert arrays.count == 10 and np.array_equal(keep, keep_again)
    assert np.allclose(arrays.rgbs, rgbs[keep]) and np.allclose(arrays.centers, splats.means.numpy()[keep])


def test_camera_pose_gives_the_frustum():
    world_from_camera = np.eye(4)
    world_from_camera[:3, 3] = (1.0, 2.0, 3.0)
    K = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]])
    pose = camera_pose(world_from_camera, K, 64, 48)
    assert np.allclose(pose.wxyz, (1, 0, 0, 0)) and np.allclose(pose.position, (1, 2, 3))
    assert pose.fov_y_rad == pytest.approx(2 * np.arctan(24 / 50)) and pose.aspect == pytest.approx(64 / 48)


def test_depth_colours_run_from_near_to_far_and_grey_behind():
    points = np.array([[0, 0, 1.0], [0, 0, 2.0], [0, 0, 3.0], [0, 0, -1.0]])
    colors = depth_colors(points, np.eye(4))
    assert np.allclose(colors[3], 0.5)
    assert colors[0][2] > colors[2][2] and colors[2][0] > colors[0][0]  # blue-ish near, yellow far


def test_class_colours_and_legend_name_the_classes():
    labels = np.array([0, 2, 2, 5])
    colors = class_colors(labels, 6)
    assert colors.shape == (4, 3) and np.allclose(colors[0], 0) and not np.allclose(colors[1], colors[3])
    legend = class_legend({2: "wall", 5: "table"}, np.unique(labels), 6)
    assert "2: wall" in legend and "5: table" in legend and "0: class 0" in legend


def test_overview_camera_looks_at_the_median_from_above():
    centres = np.random.default_rng(0).normal(size=(100, 3))
    position, look_at = overview_camera(centres, np.array([0.0, 0.0, 1.0]))
    assert np.allclose(look_at, np.median(centres, axis=0)) and position[2] > look_at[2]


def test_side_by_side_is_uint8_of_twice_the_width():
    pair = side_by_side(np.zeros((4, 5, 3)), np.ones((4, 5, 3)))
    assert pair.dtype == np.uint8 and pair.shape == (4, 10, 3) and pair[0, 0, 0] == 0 and pair[0, 9, 0] == 255
    assert side_by_side(np.zeros((680, 1200, 3)), np.zeros((680, 1200, 3))).shape == (227, 800, 3)  # every 3rd


def test_saved_scenes_of_a_run_folder_and_of_a_ply(tmp_path):
    """A run folder offers depth, classes (semantics on) and VCVP-outlier colourings (the last computed on
    first use) and its keyframes; a .ply map offers its colours only."""
    from neds_slam import datasets
    from neds_slam.run import pipeline
    from neds_slam.configs import load_config
    from neds_slam.datasets.synthetic import write_synthetic_scene
    from neds_slam.export.ply import write_ply
    from neds_slam.viewer.saved import load_saved_scene

    scene = write_synthetic_scene(tmp_path / "scene", frames=3, width=48, height=32, seed=0)
    config = load_config("synthetic", overrides={"tracking": {"iterations": 2}, "mapping": {"iterations": 2},
                                                 "keyframes": {"every": 1}, "semantics": {"scff_iterations": 2},
                                                 "run": {"progress": False, "warmup": False}})
    pipeline.run(datasets.open(scene, config.dataset), config, tmp_path / "run", device="cpu")
    saved = load_saved_scene(tmp_path / "run")
    n = saved.splats.num_gaussians
    assert set(saved.colorings) == {"depth", "classes", "VCVP outliers"} and len(saved.keyframes) == 3
    assert saved.colorings["depth"].shape == (n, 3) and saved.colorings["classes"].shape == (n, 3)
    outliers = saved.colorings["VCVP outliers"]()
    assert outliers.shape == (n, 3) and np.all(np.isclose(outliers[:, 0], 0.6) | np.isclose(outliers[:, 0], 0.95))
    assert "wall" in saved.legend or "floor" in saved.legend
    write_ply(saved.splats, tmp_path / "map.ply")
    ply = load_saved_scene(tmp_path / "map.ply")
    assert ply.colorings == {} and ply.keyframes == [] and ply.splats.num_gaussians == n
