"""The synthetic room: geometric consistency across views, classes, textures, trajectory and files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

import neds_slam.datasets as datasets
from neds_slam.cli import main as cli_main
from neds_slam.datasets.synthetic import (CLASSES, build_room, camera_trajectory, default_intrinsics, ray_cast_view,
                                          write_synthetic_scene)


@pytest.fixture(scope="module")
def scene_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 12-frame 160x120 synthetic scene written once for this module."""
    return write_synthetic_scene(tmp_path_factory.mktemp("synth") / "room", frames=12, width=160, height=120, seed=3)


def reproject(frame_i: datasets.Frame, frame_j: datasets.Frame) -> tuple[np.ndarray, np.ndarray]:
    """Back-project frame i's depth with its pose into frame j: (predicted z in j, frame j's depth there).

    Frame j's depth is read at the projected sub-pixel position by bilinear interpolation of inverse
    depth, which is exact on a plane, over 2x2 neighbourhoods that lie on one class (one surface).
    """
    K = frame_i.K
    v, u = np.nonzero(frame_i.depth > 0)
    z = frame_i.depth[v, u].astype(np.float64)
    points_camera_i = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z, np.ones_like(z)])
    camera_j_from_camera_i = np.linalg.inv(frame_j.world_from_camera) @ frame_i.world_from_camera
    points_camera_j = camera_j_from_camera_i @ points_camera_i
    zj = points_camera_j[2]
    uj = K[0, 0] * points_camera_j[0] / np.maximum(zj, 1e-9) + K[0, 2]
    vj = K[1, 1] * points_camera_j[1] / np.maximum(zj, 1e-9) + K[1, 2]
    inside = (zj > 0.1) & (uj >= 0) & (uj < frame_j.width - 1) & (vj >= 0) & (vj < frame_j.height - 1)
    zj, uj, vj = zj[inside], uj[inside], vj[inside]
    u0, v0 = np.floor(uj).astype(int), np.floor(vj).astype(int)
    fu, fv = uj - u0, vj - v0
    corners = [(v0, u0), (v0, u0 + 1), (v0 + 1, u0), (v0 + 1, u0 + 1)]
    depths = np.stack([frame_j.depth[r, c] for r, c in corners]).astype(np.float64)
    labels = np.stack([frame_j.semantics[r, c] for r, c in corners])
    one_surface = np.all(labels == labels[0], axis=0) & np.all(depths > 0, axis=0)
    weights = np.stack([(1 - fu) * (1 - fv), fu * (1 - fv), (1 - fu) * fv, fu * fv])
    inverse_depth = np.sum(weights / np.maximum(depths, 1e-9), axis=0)
    return zj[one_surface], 1.0 / inverse_depth[one_surface]


@pytest.mark.parametrize(("i", "j"), [(0, 4), (0, 11), (7, 2)])
def test_depth_consistent_across_views(scene_dir: Path, i: int, j: int):
    """Frame i's depth back-projected with its pose and re-projected into frame j matches frame j's depth
    wherever the surface is visible in both, and is never in front of what frame j sees."""
    ds = datasets.open(scene_dir)
    predicted, observed = reproject(ds[i], ds[j])
    assert len(predicted) > 0.4 * ds.width * ds.height
    tolerance = 0.002 + 0.002 * predicted
    visible = np.abs(predicted - observed) < tolerance
    assert visible.mean() > 0.9
    assert np.median(np.abs(predicted - observed)[visible]) < 2e-4
    # Frame j may see something in front of the point (occlusion) but never behind it.
    assert np.mean(observed > predicted + tolerance) < 0.015


def test_layout_files(scene_dir: Path):
    """The folder holds the Replica layout plus semantic/, camera.yaml and classes.json, all consistent."""
    assert len(list((scene_dir / "results").glob("frame*.jpg"))) == 12
    assert len(list((scene_dir / "results").glob("depth*.png"))) == 12
    assert len(list((scene_dir / "semantic").glob("semantic*.png"))) == 12
    assert np.loadtxt(scene_dir / "traj.txt").shape == (12, 16)
    camera = yaml.safe_load((scene_dir / "camera.yaml").read_text())
    assert camera == {"fx": 80.0, "fy": 80.0, "cx": 79.5, "cy": 59.5, "width": 160, "height": 120, "depth_scale": 6553.5}
    assert json.loads((scene_dir / "classes.json").read_text())["1"] == "floor"
    ds = datasets.open(scene_dir)
    assert ds.layout == "synthetic" and ds.has_semantics and ds.num_classes == len(CLASSES)
    np.testing.assert_allclose(ds.gt_world_from_camera(), camera_trajectory(12, seed=3), atol=1e-9)


def test_many_classes_visible(scene_dir: Path):
    """At least 10 semantic classes appear across the sequence, and no pixel is void."""
    ds = datasets.open(scene_dir)
    seen = set()
    for frame in ds:
        assert frame.semantics.min() > 0
        seen |= set(np.unique(frame.semantics).tolist())
    assert len(seen) >= 10


def test_textures_have_gradients_but_no_aliasing(scene_dir: Path):
    """Colors vary (tracking has gradients to use) yet neighbouring pixels rarely jump (band-limited)."""
    color = datasets.open(scene_dir)[0].color.mean(axis=2)
    gradient = np.abs(np.diff(color, axis=1))
    assert color.std() > 0.08
    assert np.mean(gradient > 0.01) > 0.3
    assert np.mean(gradient > 0.25) < 0.02


def test_trajectory_is_hand_held_like():
    """60 frames move 1-2 m and turn tens of degrees, a few cm and about a degree per frame, inside the room."""
    poses = camera_trajectory(60, seed=0)
    centres = poses[:, :3, 3]
    steps = np.linalg.norm(np.diff(centres, axis=0), axis=1)
    relative = np.einsum("nji,njk->nik", poses[:-1, :3, :3], poses[1:, :3, :3])
    angles = np.degrees(np.arccos(np.clip((np.trace(relative, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    total_angle = np.degrees(np.arccos((np.trace(poses[0, :3, :3].T @ poses[-1, :3, :3]) - 1) / 2))
    assert 1.0 <= steps.sum() <= 2.5 and 0.01 < steps.max() < 0.05
    assert 0.3 < angles.mean() < 2.5 and angles.max() < 3.0 and 20 < total_angle < 120
    assert np.all(np.abs(centres[:, :2]) < [2.5, 2.0]) and np.all((centres[:, 2] > 1.0) & (centres[:, 2] < 2.0))
    np.testing.assert_allclose(np.einsum("nij,nik->njk", poses[:, :3, :3], poses[:, :3, :3]), np.broadcast_to(np.eye(3), (60, 3, 3)), atol=1e-12)


def test_seed_changes_trajectory_and_is_deterministic():
    """The same seed gives the same trajectory; another seed a different one."""
    np.testing.assert_array_equal(camera_trajectory(5, seed=1), camera_trajectory(5, seed=1))
    assert np.abs(camera_trajectory(5, seed=1) - camera_trajectory(5, seed=2)).max() > 0.01


def test_render_depth_of_known_ray():
    """Looking straight down from 1 m above the bare floor corner gives depth 1 m and class floor."""
    camera = default_intrinsics(32, 24)
    world_from_camera = np.eye(4)
    world_from_camera[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]  # camera z = world -z
    world_from_camera[:3, 3] = [-2.7, -2.2, 1.0]  # corner: no furniture, rug or bin below
    view = ray_cast_view(build_room(0), camera.K, world_from_camera, 32, 24)
    centre = view.depth[11:13, 15:17]
    np.testing.assert_allclose(centre, 1.0, atol=1e-5)
    assert np.all(view.labels[11:13, 15:17] == 1)


def test_depth_noise_and_holes(tmp_path: Path):
    """depth_noise_m perturbs depth by about that std; hole_fraction zeroes about that fraction."""
    clean = write_synthetic_scene(tmp_path / "clean", frames=1, width=64, height=48)
    noisy = write_synthetic_scene(tmp_path / "noisy", frames=1, width=64, height=48, depth_noise_m=0.01, hole_fraction=0.2)
    d_clean, d_noisy = datasets.open(clean)[0].depth, datasets.open(noisy)[0].depth
    holes = d_noisy == 0
    assert 0.15 < holes.mean() < 0.25
    assert np.std(d_noisy[~holes] - d_clean[~holes]) == pytest.approx(0.01, rel=0.15)


def test_cli_synth(tmp_path: Path, capsys: pytest.CaptureFixture):
    """`neds-slam synth OUT --frames 2 --width 32 --height 24` writes a loadable scene and exits 0."""
    assert cli_main(["synth", str(tmp_path / "out"), "--frames", "2", "--width", "32", "--height", "24", "--seed", "1"]) == 0
    ds = datasets.open(tmp_path / "out")
    assert len(ds) == 2 and (ds.width, ds.height) == (32, 24)
    assert "wrote 2 frames" in capsys.readouterr().out
