"""Absolute trajectory error (ATE) of estimated camera poses against ground truth.

Two variants, both after a rigid (rotation + translation, no scale) least-squares alignment (Horn /
Umeyama):

* `rmse_cm` (ours, the standard TUM definition): the camera centres, i.e. the translation of
  world_from_camera, are aligned, and the true root-mean-square of the per-frame centre distances is taken.
* `mean_cm` (SplaTAM's variant, for comparison with papers that report it as "ATE RMSE"): the translations
  of camera_from_world (which are -R^T c, not camera centres) are aligned, and the per-frame distances are
  averaged (a mean, not a root-mean-square).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RigidAlignment:
    """The rigid transform applied to the estimated points: aligned = rotation @ p + translation.

    Attributes:
        rotation: float64 [3, 3].
        translation: float64 [3], metres.
    """

    rotation: np.ndarray
    translation: np.ndarray

    @property
    def matrix(self) -> np.ndarray:
        """float64 [4, 4] homogeneous form (for world_from_camera: gt_world_from_est_world)."""
        out = np.eye(4)
        out[:3, :3], out[:3, 3] = self.rotation, self.translation
        return out


@dataclass(frozen=True)
class AteResult:
    """Absolute trajectory error.

    Attributes:
        rmse_cm: Root-mean-square camera-centre error in cm after rigid alignment of the centres.
        mean_cm: SplaTAM's variant in cm: mean distance between the translations of camera_from_world,
            after rigid alignment of those translations.
        per_frame_cm: float64 [N] camera-centre error of each frame in cm (the rmse_cm variant).
        centre_mean_cm: Mean of per_frame_cm.
        median_cm: Median of per_frame_cm; max_cm its maximum.
        alignment: The rigid transform that maps estimated centres onto ground-truth centres
            (gt_world_from_est_world).
    """

    rmse_cm: float
    mean_cm: float
    per_frame_cm: np.ndarray
    centre_mean_cm: float
    median_cm: float
    max_cm: float
    alignment: RigidAlignment


def rigid_alignment(source: np.ndarray, target: np.ndarray) -> RigidAlignment:
    """Least-squares rigid transform mapping source points onto target points (Umeyama without scale).

    Args:
        source: float [N, 3] points (e.g. estimated camera centres), metres.
        target: float [N, 3] corresponding points (e.g. ground-truth centres), metres.

    Returns:
        The rotation (a proper rotation, det +1) and translation minimising sum |R s + t - target|^2.
    """
    source = np.asarray(source, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    mean_s, mean_t = source.mean(axis=0), target.mean(axis=0)
    covariance = (target - mean_t).T @ (source - mean_s)
    U, _, Vt = np.linalg.svd(covariance)
    # Without the sign fix the SVD may return a reflection for degenerate or noisy point sets.
    sign = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
    rotation = U @ sign @ Vt
    return RigidAlignment(rotation=rotation, translation=mean_t - rotation @ mean_s)


def _check_poses(name: str, poses: np.ndarray) -> np.ndarray:
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4) or len(poses) == 0:
        raise ValueError(f"{name} must be [N, 4, 4] with N >= 1, got shape {poses.shape}")
    if not np.all(np.isfinite(poses)):
        raise ValueError(f"{name} has non-finite entries (drop frames without a valid pose first)")
    return poses


def _aligned_distances(source: np.ndarray, target: np.ndarray, align: bool) -> tuple[np.ndarray, RigidAlignment]:
    alignment = rigid_alignment(source, target) if align else RigidAlignment(np.eye(3), np.zeros(3))
    aligned = source @ alignment.rotation.T + alignment.translation
    return np.linalg.norm(aligned - target, axis=1), alignment


def ate(est_world_from_camera: np.ndarray, gt_world_from_camera: np.ndarray, *, align: bool = True) -> AteResult:
    """Absolute trajectory error of an estimated trajectory (see the module docstring for the variants).

    Args:
        est_world_from_camera: float [N, 4, 4] estimated poses (OpenCV camera axes), metres.
        gt_world_from_camera: float [N, 4, 4] ground-truth poses of the same frames, metres.
        align: Rigidly align before measuring (the standard); False measures in the given frames.

    Returns:
        The errors in centimetres and the alignment used.
    """
    est = _check_poses("est_world_from_camera", est_world_from_camera)
    gt = _check_poses("gt_world_from_camera", gt_world_from_camera)
    if est.shape != gt.shape:
        raise ValueError(f"est_world_from_camera {est.shape} and gt_world_from_camera {gt.shape} differ in shape")
    centre_errors, alignment = _aligned_distances(est[:, :3, 3], gt[:, :3, 3], align)
    splatam_errors, _ = _aligned_distances(np.linalg.inv(est)[:, :3, 3], np.linalg.inv(gt)[:, :3, 3], align)
    per_frame_cm = 100.0 * centre_errors
    return AteResult(
        rmse_cm=float(np.sqrt(np.mean(per_frame_cm**2))),
        mean_cm=float(100.0 * np.mean(splatam_errors)),
        per_frame_cm=per_frame_cm,
        centre_mean_cm=float(np.mean(per_frame_cm)),
        median_cm=float(np.median(per_frame_cm)),
        max_cm=float(np.max(per_frame_cm)),
        alignment=alignment,
    )
