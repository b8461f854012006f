"""The Kinect-like sensor model of the synthetic room: each artefact where it belongs, of the right size."""

import numpy as np
import pytest

from neds_slam.datasets.sensor_noise import KinectNoise, corrupt_depth, depth_edges, jitter_poses


def _step_depth(width: int = 320, height: int = 240) -> np.ndarray:
    """A box at 1 m in front of a wall at 3 m: one vertical depth edge at x = width / 2."""
    depth = np.full((height, width), 3.0, dtype=np.float32)
    depth[:, : width // 2] = 1.0
    return depth


NO_NOISE = dict(noise_base_m=0.0, noise_quadratic=0.0, hole_blobs=0)


def test_flying_pixels_lie_between_the_surfaces_and_only_at_the_edge():
    depth = _step_depth()
    out = corrupt_depth(depth, KinectNoise(edge_hole_probability=0.0, flying_pixel_probability=1.0, **NO_NOISE),
                        np.random.default_rng(0))
    changed = np.abs(out - depth) > 1e-6
    columns = np.nonzero(changed.any(axis=0))[0]
    assert set(columns) == {159, 160}  # floor(1.5) = 1 pixel on either side of the jump between 159 and 160
    moved = out[changed]
    assert moved.size == 2 * 240 and np.all((moved > 1.0) & (moved < 3.0))


def test_the_edge_band_scales_with_the_image():
    """At 640 pixels of width the band is floor(1.5 x 2) = 3 pixels on either side, and every pixel of it
    can fly (the depths it mixes come from as far as the band reaches)."""
    depth = _step_depth(640, 60)
    out = corrupt_depth(depth, KinectNoise(edge_hole_probability=0.0, flying_pixel_probability=1.0, **NO_NOISE),
                        np.random.default_rng(0))
    changed = np.abs(out - depth) > 1e-6
    assert set(np.nonzero(changed.any(axis=0))[0]) == set(range(317, 323))
    assert changed[:, 317].all() and changed[:, 322].all()


def test_shadow_holes_fall_on_the_far_side():
    depth = _step_depth()
    out = corrupt_depth(depth, KinectNoise(edge_hole_probability=1.0, flying_pixel_probability=0.0, **NO_NOISE),
                        np.random.default_rng(0))
    holes = out == 0
    assert holes.any() and np.all(depth[holes] == 3.0)


def test_noise_grows_with_distance_as_the_kinect_model():
    rng = np.random.default_rng(1)
    noise = KinectNoise(flying_pixel_probability=0.0, edge_hole_probability=0.0, hole_blobs=0)
    for z in (1.0, 3.0):
        flat = np.full((200, 200), z, dtype=np.float32)
        sigma = float(np.std(corrupt_depth(flat, noise, rng) - z))
        assert sigma == pytest.approx(0.0012 + 0.0019 * (z - 0.4) ** 2, rel=0.05)


def test_hole_blobs_invalidate_discs():
    flat = np.full((240, 320), 2.0, dtype=np.float32)
    out = corrupt_depth(flat, KinectNoise(hole_blobs=3, noise_base_m=0.0, noise_quadratic=0.0), np.random.default_rng(2))
    fraction = float((out == 0).mean())
    assert 0.001 < fraction < 3 * np.pi * (0.03 * 320) ** 2 / flat.size


def test_depth_edges_find_the_jump():
    edges, near, far = depth_edges(_step_depth(), 0.08)
    assert set(np.nonzero(edges.any(axis=0))[0]) == {159, 160}
    assert near[0, 159] == 1.0 and far[0, 159] == 3.0
    wide, near, far = depth_edges(_step_depth(), 0.08, radius=2)
    assert set(np.nonzero(wide.any(axis=0))[0]) == {158, 159, 160, 161} and far[0, 158] == 3.0


def test_pose_jitter_is_small_and_rigid():
    poses = np.repeat(np.eye(4)[None], 50, axis=0)
    out = jitter_poses(poses, KinectNoise(), np.random.default_rng(3))
    shift = np.linalg.norm(out[:, :3, 3], axis=-1)
    assert 0.0005 < shift.mean() < 0.01
    for pose in out:
        assert np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-9)
    angles = np.degrees(np.arccos(np.clip((np.trace(out[:, :3, :3], axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert 0.01 < angles.mean() < 0.5


def test_bad_strengths_are_named():
    with pytest.raises(ValueError, match="flying_pixel_probability"):
        KinectNoise(flying_pixel_probability=1.5)
    with pytest.raises(ValueError, match="pose_jitter_m"):
        KinectNoise(pose_jitter_m=-1)


def test_the_kinect_room_differs_from_the_clean_one_only_in_depth_and_poses(tmp_path):
    from neds_slam.datasets.image_io import read_depth_raw
    from neds_slam.datasets.synthetic import write_synthetic_scene

    clean = write_synthetic_scene(tmp_path / "clean", frames=2, width=64, height=48)
    noisy = write_synthetic_scene(tmp_path / "kinect", frames=2, width=64, height=48, kinect=KinectNoise())
    assert not np.array_equal(np.loadtxt(clean / "traj.txt"), np.loadtxt(noisy / "traj.txt"))
    a = read_depth_raw(clean / "results" / "depth000001.png")
    b = read_depth_raw(noisy / "results" / "depth000001.png")
    assert (b == 0).sum() > (a == 0).sum()
    # A clean scene is unchanged by the model's existence (its own random stream).
    again = write_synthetic_scene(tmp_path / "again", frames=2, width=64, height=48)
    assert np.array_equal(read_depth_raw(again / "results" / "depth000001.png"), a)
