"""ATE: rigid alignment removes a rigid offset; hand-computed values of both variants."""

from __future__ import annotations

import numpy as np
import pytest

from neds_slam.datasets.synthetic import camera_trajectory
from neds_slam.evaluation.trajectory import ate, rigid_alignment


def rigid(angle_deg: float, axis: int, translation) -> np.ndarray:
    """A 4x4 rigid transform rotating angle_deg about a coordinate axis, then translating."""
    a = np.deg2rad(angle_deg)
    i, j = [k for k in range(3) if k != axis]
    out = np.eye(4)
    out[i, i], out[i, j], out[j, i], out[j, j] = np.cos(a), -np.sin(a), np.sin(a), np.cos(a)
    out[:3, 3] = translation
    return out


def test_rigid_offset_gives_zero_after_alignment():
    """A trajectory expressed in another world frame (rotated 30 deg, shifted 1 m) has centre ATE 0."""
    gt = camera_trajectory(20, seed=0)
    offset = rigid(30.0, 2, [1.0, -0.5, 0.2])
    est = offset @ gt
    result = ate(est, gt)
    assert result.rmse_cm < 1e-8
    np.testing.assert_allclose(result.alignment.matrix, np.linalg.inv(offset), atol=1e-9)
    assert result.per_frame_cm.shape == (20,)


def test_splatam_variant_depends_on_world_frame():
    """SplaTAM's variant is 0 for a perfect estimate but not invariant to a change of world frame (its
    points -R^T c do not move rigidly), which is why rmse_cm is the primary number."""
    gt = camera_trajectory(20, seed=0)
    assert ate(gt.copy(), gt).mean_cm < 1e-8
    assert ate(rigid(30.0, 2, [1.0, -0.5, 0.2]) @ gt, gt).mean_cm > 1.0


def test_hand_computed_rmse_vs_mean():
    """Without alignment, centre errors 1, 1, 1, 5 cm give RMSE sqrt(7) cm and mean 2 cm."""
    gt = np.stack([rigid(0, 2, [0.1 * i, 0, 0]) for i in range(4)])
    est = gt.copy()
    est[:, 0, 3] += [0.01, 0.01, 0.01, 0.05]
    result = ate(est, gt, align=False)
    assert result.rmse_cm == pytest.approx(np.sqrt(7.0))
    assert result.centre_mean_cm == pytest.approx(2.0)
    np.testing.assert_allclose(result.per_frame_cm, [1, 1, 1, 5])
    # With identity rotations camera_from_world's translation is -centre: the same errors, averaged.
    assert result.mean_cm == pytest.approx(2.0)
    assert result.max_cm == pytest.approx(5.0) and result.median_cm == pytest.approx(1.0)


def test_splatam_variant_sees_rotation_error():
    """A 90-degree heading error at the centre (1, 0, 0) moves camera_from_world's translation by sqrt 2 m."""
    gt = rigid(0, 2, [1.0, 0, 0])[None]
    est = rigid(90, 2, [1.0, 0, 0])[None]
    result = ate(est, gt, align=False)
    assert result.rmse_cm == pytest.approx(0.0)
    assert result.mean_cm == pytest.approx(100 * np.sqrt(2.0))


def test_alignment_minimises_error():
    """With noise, alignment never raises the RMSE and returns a proper rotation."""
    rng = np.random.default_rng(0)
    gt = camera_trajectory(30, seed=1)
    est = rigid(10, 0, [0.3, 0.1, 0.0]) @ gt
    est[:, :3, 3] += rng.normal(0, 0.01, size=(30, 3))
    aligned, raw = ate(est, gt), ate(est, gt, align=False)
    assert aligned.rmse_cm < raw.rmse_cm
    assert 0.5 < aligned.rmse_cm < 2.5  # ~ sqrt(3) cm of isotropic 1 cm noise, less the fitted part
    assert np.linalg.det(aligned.alignment.rotation) == pytest.approx(1.0)


def test_rigid_alignment_recovers_transform():
    """rigid_alignment finds R, t exactly for noise-free non-degenerate points."""
    points = np.random.default_rng(2).normal(size=(10, 3))
    transform = rigid(-40, 1, [0.5, 2.0, -1.0])
    target = points @ transform[:3, :3].T + transform[:3, 3]
    alignment = rigid_alignment(points, target)
    np.testing.assert_allclose(alignment.matrix, transform, atol=1e-10)


def test_bad_inputs():
    """Mismatched shapes and non-finite poses are errors naming the argument."""
    gt = camera_trajectory(3)
    with pytest.raises(ValueError, match="differ in shape"):
        ate(gt[:2], gt)
    bad = gt.copy()
    bad[1, 0, 3] = np.nan
    with pytest.raises(ValueError, match="est_world_from_camera has non-finite"):
        ate(bad, gt)
    with pytest.raises(ValueError, match=r"gt_world_from_camera must be \[N, 4, 4\]"):
        ate(gt, gt[:, :3])
