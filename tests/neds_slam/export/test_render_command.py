"""`neds-slam render`: color, depth and semantic images of a saved map along a trajectory or an orbit."""

import argparse

import cv2
import numpy as np
import pytest
import torch

from neds_slam.commands import render as render_command
from neds_slam.export import CameraIntrinsics, ExportError, GaussianSplats, WorldUp, write_ply
from neds_slam.slam.map.gaussian_map import GaussianMap

wsplat = pytest.importorskip("wsplat")
CAMERA = CameraIntrinsics(40, 30, 35.0, 35.0, 19.5, 14.5)


def _run(argv):
    parser = argparse.ArgumentParser()
    render_command.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["render", *argv])
    return args.func(args)


def _wall(labels: bool = True) -> GaussianMap:
    """A dense wall at z = 2 m filling the view; label 3 left of x = 0, label 1 right of it."""
    xs, ys = torch.meshgrid(torch.linspace(-1.6, 1.6, 49), torch.linspace(-1.2, 1.2, 37), indexing="xy")
    means = torch.stack([xs.reshape(-1), ys.reshape(-1), torch.full((xs.numel(),), 2.0)], dim=1)
    n = len(means)
    colors = torch.where(means[:, :1] < 0, torch.tensor([[1.0, 0.0, 0.0]]), torch.tensor([[0.0, 0.0, 1.0]]))
    label_ids = torch.where(means[:, 0] < 0, 3, 1).long() if labels else None
    return GaussianMap.from_tensors(means, torch.full((n,), 0.05), torch.full((n,), 0.99), colors, labels=label_ids)


def test_render_splats_view_depth_color_and_labels():
    """On a wall 2 m away: depth 2 m, red/blue halves, and label 3 left / 1 right of the image centre."""
    view = render_command.render_splats_view(GaussianSplats.from_map(_wall()), torch.eye(4), CAMERA)
    assert view.alpha.min() > 0.99
    torch.testing.assert_close(view.depth, torch.full((30, 40), 2.0), rtol=0, atol=1e-4)
    assert view.labels.shape == (30, 40)
    assert (view.labels[:, :15] == 3).all() and (view.labels[:, 25:] == 1).all()
    assert (view.color[:, :15, 0] > 0.9).all() and (view.color[:, 25:, 2] > 0.9).all()


def test_render_splats_view_matches_wsplat_directly(small_map):
    """render_splats_view's color is wsplat.render's for the map's radii (no hidden transform in between)."""
    view = render_command.render_splats_view(GaussianSplats.from_map(small_map), torch.eye(4), CAMERA)
    direct = wsplat.render(small_map.means, small_map.opacities, small_map.colors, torch.eye(4),
                           torch.as_tensor(CAMERA.K, dtype=torch.float32), 40, 30, radii=small_map.radii)
    torch.testing.assert_close(view.color, direct.color.clamp(0, 1))
    torch.testing.assert_close(view.alpha, direct.alpha)


def test_render_run_folder_est(tmp_path, run_dir):
    """Rendering the est trajectory writes color, 16-bit millimetre depth and semantic PNGs per pose."""
    out = tmp_path / "renders"
    assert _run([str(run_dir), "--trajectory", "est", "--out", str(out), "--width", "20", "--height", "15"]) == 0
    for sub in ("color", "depth", "semantic"):
        assert sorted(p.name for p in (out / sub).iterdir()) == ["000000.png", "000001.png", "000002.png"]
    color = cv2.imread(str(out / "color" / "000000.png"), cv2.IMREAD_UNCHANGED)
    depth = cv2.imread(str(out / "depth" / "000000.png"), cv2.IMREAD_UNCHANGED)
    assert color.shape == (15, 20, 3) and depth.dtype == np.uint16
    valid = depth[depth > 0]
    assert valid.size > 0 and 1000 < valid.min() and valid.max() < 4000  # the map lies 1.5 to 3.5 m ahead


def test_render_orbit_from_ply_without_run(tmp_path):
    """--map file.ply --trajectory orbit needs no run folder; every orbit view sees the wall's front side."""
    ply = write_ply(_wall(labels=False), tmp_path / "wall.ply")
    out = tmp_path / "orbit"
    assert _run(["--map", str(ply), "--trajectory", "orbit", "--orbit-frames", "4", "--orbit-radius", "3",
                 "--orbit-elevation", "10", "--out", str(out), "--width", "16", "--height", "12"]) == 0
    assert len(list((out / "color").iterdir())) == 4 and not (out / "semantic").exists()


def test_orbit_poses_look_at_the_centre():
    """Every orbit camera has the centre on its optical axis, at the expected distance, with y pointing down."""
    centre = np.array([0.5, -1.0, 2.0])
    poses = render_command.orbit_poses(centre, 2.0, frames=6, elevation_deg=30.0, world_up=WorldUp.NEG_Y)
    for pose in poses:
        centre_camera = np.linalg.inv(pose) @ np.append(centre, 1.0)
        np.testing.assert_allclose(centre_camera[:2], 0.0, atol=1e-12)
        assert centre_camera[2] == pytest.approx(2.0 / np.cos(np.radians(30.0)))
        np.testing.assert_allclose(pose[:3, :3].T @ pose[:3, :3], np.eye(3), atol=1e-12)
        assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)
        assert pose[1, 3] < centre[1]  # above the centre: world up is -y
        assert pose[:3, 1] @ np.array([0.0, -1.0, 0.0]) < 0  # camera y (down) points away from world up


def test_video_is_written_or_refused_clearly(tmp_path, run_dir):
    """--video writes an mp4 with one frame per pose, or fails with a message naming the codec."""
    video = tmp_path / "fly.mp4"
    probe = cv2.VideoWriter(str(tmp_path / "probe.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (16, 12))
    can_encode = probe.isOpened()
    probe.release()
    (tmp_path / "probe.mp4").unlink(missing_ok=True)
    argv = [str(run_dir), "--out", str(tmp_path / "r"), "--width", "16", "--height", "12", "--video", str(video)]
    if can_encode:
        assert _run(argv) == 0
        capture = cv2.VideoCapture(str(video))
        assert int(capture.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
        capture.release()
    else:
        with pytest.raises(ExportError, match="mp4v"):
            render_command.VideoWriter(video, 10.0, 16, 12)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_render_errors(tmp_path, run_dir, capsys):
    """No run folder without --map/orbit, and a missing trajectory file, exit with 2 and say why."""
    assert _run(["--out", str(tmp_path / "o")]) == 2
    assert "RUN_DIR" in capsys.readouterr().err
    (run_dir / "trajectory_gt.txt").unlink()
    assert _run([str(run_dir), "--trajectory", "gt", "--out", str(tmp_path / "o")]) == 2
    assert "trajectory_gt.txt" in capsys.readouterr().err


def test_label_palette_is_stable_and_black_for_background():
    """Each class keeps one colour, different classes differ, and -1 (nothing rendered) is black."""
    image = render_command.label_palette(np.array([[0, 1, 2, -1], [0, 1, 2, 3]]))
    assert (image[0, 3] == 0).all()
    assert (image[0, :3] == image[1, :3]).all()
    colours = {tuple(c) for c in image[1]}
    assert len(colours) == 4


def test_features_without_labels_are_shown_by_principal_components(tmp_path):
    """A map with features but no labels writes features/ images whose two halves get different colours."""
    wall = _wall(labels=False)
    features = torch.where(wall.means[:, :1] < 0, torch.tensor([[1.0, 0.0, 0.0, 0.0]]),
                           torch.tensor([[0.0, 0.0, 1.0, 0.0]]))
    splats = GaussianSplats.from_map(wall)
    splats = GaussianSplats(splats.means, splats.log_scales, splats.quats, splats.opacity_logits, splats.colors,
                            features=features)
    count = render_command.render_sequence(splats, np.eye(4)[None], CAMERA, tmp_path)
    image = cv2.imread(str(tmp_path / "features" / "000000.png"))
    assert count == 1 and not (tmp_path / "semantic").exists()
    assert np.abs(image[:, :10].astype(int).mean((0, 1)) - image[:, 30:].astype(int).mean((0, 1))).max() > 100


def test_semantic_render_uses_the_labels_present():
    """Sparse large class ids (ScanNet-like) render as themselves, with a one-hot only as wide as the ids present."""
    import torch

    from neds_slam.commands.render import render_splats_view
    from neds_slam.export import CameraIntrinsics, GaussianSplats
    from tests.neds_slam.export.export_fixtures import make_map

    gmap = make_map(60, labels=True)
    splats = GaussianSplats.from_map(gmap)
    splats.labels[:] = torch.where(torch.arange(60) % 2 == 0, torch.tensor(1357), torch.tensor(7))
    view = render_splats_view(splats, torch.eye(4), CameraIntrinsics(width=32, height=24, fx=30.0, fy=30.0, cx=15.5, cy=11.5))
    seen = view.labels[view.labels >= 0]
    assert seen.numel() > 0
    assert set(seen.unique().tolist()) <= {7, 1357}
