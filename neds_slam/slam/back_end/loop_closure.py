"""Loop closure: recognise a place seen long ago, verify it on the geometry, and correct the keyframes' poses
and the map with a pose graph.

1. Every keyframe is described once (`LoopDetector.add`): ORB keypoints and descriptors of its colour image
   (OpenCV), each with its camera-frame 3-D point from the depth.
2. A new keyframe is compared with keyframes at least `min_separation` keyframes older
   (`LoopDetector.detect`): descriptor matches passing Lowe's ratio test; the `candidates` old keyframes
   with the most matches, and at least `min_matches`, are verified.
3. Verification is geometric and cannot be satisfied by appearance alone: a rigid transform from the
   matched 3-D points (RANSAC over Kabsch fits) starts point-to-plane ICP of the new keyframe's depth against
   the old keyframe's depth at its pose (`neds_slam.slam.depth_icp`). The loop is accepted only if ICP
   accepts it (`min_inlier_fraction`), its residual is small (`max_rms_m`) and the new keyframe's pose it
   implies is within `max_correction_m` of the tracked one. Each refusal's reason is kept
   (`LoopDetector.last_refusals`).
4. The keyframe pose graph (odometry edges from the keyframes' current poses, plus the loop edge) is
   optimised with the run's first keyframe fixed (`close_loop`, `neds_slam.slam.back_end.pose_graph`), and
   every Gaussian moves rigidly with the keyframe that created it (`move_gaussians`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import cv2
import numpy as np
import torch

from neds_slam.configs import IcpConfig, LoopClosureConfig
from neds_slam.common.poses import invert_rigid
from neds_slam.slam.back_end.pose_graph import PoseEdge, optimise_pose_graph, require_gtsam
from neds_slam.slam.depth_icp import depth_pyramid, icp_pose
from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.slam.view import View

#: ORB keypoints per keyframe (OpenCV's default is 500; more keeps retrieval stable on weakly textured walls).
ORB_FEATURES = 1000
#: Lowe's ratio test: a match counts when its distance is under this fraction of the second best's.
RATIO = 0.8
#: RANSAC of the rigid start: hypotheses from 3 matches, a match agrees within this distance (metres)...
RANSAC_INLIER_M = 0.05
RANSAC_ITERATIONS = 256
#: ... and the start needs at least this many agreeing matches and this fraction of them: a revisit's
#: matches mostly agree (68 % of 209 on the synthetic room), a look-alike's agree by chance (under 10 %).
MIN_RIGID_INLIERS = 12
MIN_RIGID_FRACTION = 0.3
#: Depth ICP of the verification: coarse to fine over this many levels, more steps than tracking's since
#: the rigid start can be a few centimetres off.
ICP_LEVELS = 3
ICP_ITERATIONS = 10


@dataclass(frozen=True)
class LoopEdge:
    """A verified loop between an old keyframe and the newest one.

    Attributes:
        old: frame index of the old keyframe.
        new: frame index of the new keyframe.
        new_from_old: [4, 4] float64 measured relative pose, camera_from_world[new] @ inv(camera_from_world[old]).
        matches: ORB matches between the two that passed the ratio test.
        inlier_fraction: ICP's matched fraction of the new keyframe's pixels with a normal.
        rms_m: ICP's RMS point-to-plane residual of the matches, metres.
    """

    old: int
    new: int
    new_from_old: np.ndarray
    matches: int
    inlier_fraction: float
    rms_m: float


@dataclass(frozen=True)
class _Features:
    """One keyframe's ORB description: descriptors [M, 32] uint8 and camera-frame points [M, 3] float64 (metres)."""

    descriptors: np.ndarray
    points_camera: np.ndarray


#: A keyframe whose pose changed by less than this (in any entry of camera_from_world) did not move.
MOVE_TOLERANCE = 1e-7


class LoopDetector:
    """Finds and verifies revisits among the keyframes of a run.

    Args:
        config: the loop-closure settings.
        K: [3, 3] pinhole intrinsics in pixels of the keyframes' images.
    """

    def __init__(self, config: LoopClosureConfig, K: torch.Tensor):
        if K.shape != (3, 3):
            raise ValueError(f"K: expected shape [3, 3], got {list(K.shape)}")
        require_gtsam()  # before the first frame: a missing extra must not surface at the first loop
        self.config = config
        self.K = K.detach().to("cpu", torch.float64)
        self._orb = cv2.ORB_create(nfeatures=ORB_FEATURES)
        self._matcher = cv2.BFMatcher(cv2.NORM_HAMMING)
        self._features: dict[int, _Features] = {}
        #: Why each candidate of the last `detect` was refused (one line each, naming the frames).
        self.last_refusals: list[str] = []
        self._icp = IcpConfig(levels=ICP_LEVELS, iterations=ICP_ITERATIONS,
                              min_inlier_fraction=config.min_inlier_fraction)

    def add(self, view: View) -> None:
        """Describe a new keyframe: ORB keypoints and descriptors of its colour with their 3-D points (the
        keypoints without a depth are dropped)."""
        color = view.color.detach().to("cpu").numpy()
        gray = cv2.cvtColor((np.clip(color, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8), cv2.COLOR_RGB2GRAY)
        keypoints, descriptors = self._orb.detectAndCompute(gray, None)
        depth = view.depth.detach().to("cpu", torch.float64).numpy()
        if descriptors is None or not keypoints:
            self._features[view.frame_index] = _Features(np.zeros((0, 32), np.uint8), np.zeros((0, 3)))
            return
        uv = np.array([k.pt for k in keypoints], dtype=np.float64)
        columns = np.clip(np.rint(uv[:, 0]).astype(int), 0, depth.shape[1] - 1)
        rows = np.clip(np.rint(uv[:, 1]).astype(int), 0, depth.shape[0] - 1)
        z = depth[rows, columns]
        keep = z > 0
        k = self.K.numpy()
        # The keypoint's own (sub-pixel) position, at the depth of the pixel it falls in.
        points = np.stack([(uv[:, 0] - k[0, 2]) / k[0, 0] * z, (uv[:, 1] - k[1, 2]) / k[1, 1] * z, z], axis=-1)
        self._features[view.frame_index] = _Features(descriptors[keep], points[keep])

    def detect(self, view: View, keyframes: Sequence[View]) -> LoopEdge | None:
        """The best verified loop from `view` (the newest keyframe, already added) to an old keyframe, or None.

        Args:
            view: the newest keyframe.
            keyframes: the run's keyframes, oldest first (`view` may be among them).

        Returns:
            The accepted edge with the largest ICP inlier fraction, or None; `last_refusals` says why each
            candidate (or the retrieval) was refused.
        """
        self.last_refusals = []
        if view.frame_index not in self._features:
            raise ValueError(f"view: keyframe {view.frame_index} was not added (LoopDetector.add) before detect")
        position = next((p for p, k in enumerate(keyframes) if k.frame_index == view.frame_index), len(keyframes))
        old_enough = [k for k in keyframes[: max(position - self.config.min_separation + 1, 0)]
                      if k.frame_index in self._features]
        if not old_enough:
            self.last_refusals.append(f"keyframe {view.frame_index}: no keyframe {self.config.min_separation} or "
                                      "more keyframes older")
            return None
        new = self._features[view.frame_index]
        scored = [(len(matches), old, matches) for old in old_enough
                  for matches in [self._matches(new, self._features[old.frame_index])]]
        scored.sort(key=lambda s: -s[0])
        chosen = [s for s in scored if s[0] >= self.config.min_matches][: self.config.candidates]
        if not chosen:
            best = scored[0]
            self.last_refusals.append(f"keyframe {view.frame_index}: no old keyframe with {self.config.min_matches} ORB "
                                      f"matches (best: {best[1].frame_index} with {best[0]})")
            return None
        accepted = [edge for _, old, matches in chosen
                    for edge in [self._verify(view, old, new, self._features[old.frame_index], matches)] if edge is not None]
        return max(accepted, key=lambda e: e.inlier_fraction, default=None)

    def _matches(self, new: _Features, old: _Features) -> list[tuple[int, int]]:
        """(new row, old row) of the descriptor matches passing the ratio test."""
        if len(new.descriptors) < 2 or len(old.descriptors) < 2:
            return []
        pairs = self._matcher.knnMatch(new.descriptors, old.descriptors, k=2)
        return [(p[0].queryIdx, p[0].trainIdx) for p in pairs if len(p) == 2 and p[0].distance < RATIO * p[1].distance]

    def _verify(self, view: View, old: View, new: _Features, old_features: _Features,
                matches: list[tuple[int, int]]) -> LoopEdge | None:
        """The loop edge old -> view when the geometry agrees, else None with the reason in last_refusals."""
        name = f"keyframe {view.frame_index} -> {old.frame_index} ({len(matches)} matches)"
        rows = np.array(matches)
        points_new, points_old = new.points_camera[rows[:, 0]], old_features.points_camera[rows[:, 1]]
        new_from_old, agreeing = rigid_ransac(points_old, points_new, seed=view.frame_index)
        needed = max(MIN_RIGID_INLIERS, math.ceil(MIN_RIGID_FRACTION * len(matches)))
        if agreeing < needed:
            self.last_refusals.append(f"{name}: refused, only {agreeing} matches agree on one rigid motion "
                                      f"(under {needed})")
            return None
        device = view.depth.device
        old_pose = old.camera_from_world.detach().to(device, torch.float32)
        start = torch.as_tensor(new_from_old, dtype=torch.float64, device=device) @ old_pose.double()
        K = self.K.to(torch.float32)
        source = depth_pyramid(view.depth, K, ICP_LEVELS, self._icp.edge_fraction)
        reference = depth_pyramid(old.depth.to(device), K, ICP_LEVELS, self._icp.edge_fraction)
        result = icp_pose(source, reference, old_pose, start.float(), self._icp)
        if not result.accepted:
            self.last_refusals.append(f"{name}: refused by ICP, {result.reason}")
            return None
        if not result.rms_residual_m <= self.config.max_rms_m:
            self.last_refusals.append(f"{name}: refused, ICP residual {1000 * result.rms_residual_m:.1f} mm RMS "
                                      f"(over {1000 * self.config.max_rms_m:.1f} mm)")
            return None
        implied = result.camera_from_world.double()
        correction = float(torch.linalg.vector_norm(invert_rigid(implied)[:3, 3]
                                                    - invert_rigid(view.camera_from_world.detach().to(device).double())[:3, 3]))
        if correction > self.config.max_correction_m:
            self.last_refusals.append(f"{name}: refused, it would move the keyframe {100 * correction:.0f} cm "
                                      f"(over {100 * self.config.max_correction_m:.0f} cm)")
            return None
        measured = (implied @ invert_rigid(old_pose.double())).cpu().numpy()
        return LoopEdge(old.frame_index, view.frame_index, measured, len(matches), result.inlier_fraction,
                        result.rms_residual_m)


def rigid_ransac(points_a: np.ndarray, points_b: np.ndarray, *, seed: int = 0) -> tuple[np.ndarray, int]:
    """b_from_a [4, 4] float64 mapping points_a onto points_b (RANSAC over 3-point Kabsch fits, refit on the
    agreeing pairs), and how many pairs agree within RANSAC_INLIER_M.

    Args:
        points_a: [M, 3] points in frame a, metres.
        points_b: [M, 3] the same points in frame b.
        seed: the hypotheses' random seed (a run is reproducible).
    """
    count = len(points_a)
    if count < 3:
        return np.eye(4), 0
    rng = np.random.default_rng(seed)
    best = np.zeros(count, dtype=bool)
    for _ in range(RANSAC_ITERATIONS):
        sample = rng.choice(count, 3, replace=False)
        transform = kabsch(points_a[sample], points_b[sample])
        agree = _residuals(transform, points_a, points_b) < RANSAC_INLIER_M
        if agree.sum() > best.sum():
            best = agree
    if best.sum() < 3:
        return np.eye(4), int(best.sum())
    transform = kabsch(points_a[best], points_b[best])
    agree = _residuals(transform, points_a, points_b) < RANSAC_INLIER_M
    return transform, int(agree.sum())


def kabsch(points_a: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    """b_from_a [4, 4] float64, the least-squares rigid transform of points_a [M, 3] onto points_b [M, 3]."""
    centre_a, centre_b = points_a.mean(axis=0), points_b.mean(axis=0)
    u, _, vt = np.linalg.svd((points_a - centre_a).T @ (points_b - centre_b))
    reflection = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rotation = vt.T @ np.diag([1.0, 1.0, reflection]) @ u.T
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = centre_b - rotation @ centre_a
    return transform


def _residuals(b_from_a: np.ndarray, points_a: np.ndarray, points_b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(points_a @ b_from_a[:3, :3].T + b_from_a[:3, 3] - points_b, axis=1)


def loop_graph_edges(keyframes: Sequence[View], loop: LoopEdge, config: LoopClosureConfig,
                     earlier: Sequence[LoopEdge] = ()) -> list[PoseEdge]:
    """The keyframe pose graph's edges: odometry between consecutive keyframes from their current poses (the
    config's odometry sigmas), the loops closed before (`earlier`, whose keyframes are still there: their
    measured relative poses keep holding after the next closure), then the new loop edge (loop sigmas)."""
    poses = [k.camera_from_world.detach().to("cpu", torch.float64).numpy() for k in keyframes]
    edges = [PoseEdge(a.frame_index, b.frame_index, pose_b @ np.linalg.inv(pose_a), config.odometry_sigma_rotation,
                      config.odometry_sigma_translation)
             for a, b, pose_a, pose_b in zip(keyframes, keyframes[1:], poses, poses[1:])]
    present = {k.frame_index for k in keyframes}
    for edge in [*earlier, loop]:
        if edge.old in present and edge.new in present:
            edges.append(PoseEdge(edge.old, edge.new, np.asarray(edge.new_from_old, np.float64),
                                  config.loop_sigma_rotation, config.loop_sigma_translation))
    return edges


def close_loop(keyframes: Sequence[View], loop: LoopEdge, config: LoopClosureConfig,
               earlier: Sequence[LoopEdge] = ()) -> dict[int, torch.Tensor]:
    """The keyframes' poses after the pose graph with the loop edge is optimised, the run's first keyframe
    (keyframes[0]) fixed.

    Args:
        keyframes: the run's keyframes, oldest first; `loop.old` and `loop.new` among them.
        loop: the verified loop edge.
        config: the edges' standard deviations.
        earlier: the loops closed before in the run, kept as edges of the graph.

    Returns:
        frame index -> new camera_from_world [4, 4] float32, on the views' device.
    """
    if not keyframes:
        raise ValueError("keyframes: empty")
    device = keyframes[0].camera_from_world.device
    poses = {k.frame_index: k.camera_from_world.detach().to("cpu", torch.float64).numpy() for k in keyframes}
    optimised = optimise_pose_graph(poses, loop_graph_edges(keyframes, loop, config, earlier),
                                    fixed=keyframes[0].frame_index)
    return {index: torch.as_tensor(pose, dtype=torch.float32).to(device) for index, pose in optimised.items()}


@torch.no_grad()
def move_gaussians(gmap: GaussianMap, before: dict[int, torch.Tensor], after: dict[int, torch.Tensor]) -> int:
    """Move each Gaussian rigidly with its anchor keyframe: means_world <- inv(after) @ before @ means_world,
    where `before` and `after` are its keyframe's camera_from_world before and after the loop closure (its
    point stays where that keyframe's camera saw it). Isotropic radii, opacities and colours are unchanged; the
    moved rows' Adam moments of `means` are zeroed (they pointed along the old frame).

    Args:
        gmap: a map with anchors (`GaussianMap(with_anchors=True)`).
        before: frame index -> [4, 4] a keyframe's camera_from_world before.
        after: frame index -> [4, 4] its camera_from_world after; keyframes in only one dict do not move.

    Returns:
        How many Gaussians moved.
    """
    anchors = gmap.anchors
    if anchors is None:
        raise ValueError("gmap: records no anchors (make it with GaussianMap(with_anchors=True))")
    # Keyframes the closure left where they were (the fixed first one, any the graph did not move) keep their
    # Gaussians and those Gaussians' Adam moments as they are.
    frames = sorted(f for f in set(before) & set(after)
                    if not torch.allclose(before[f].double(), after[f].to(before[f].device).double(), atol=MOVE_TOLERANCE, rtol=0))
    if not frames or gmap.num_gaussians == 0:
        return 0
    device = gmap.device
    # One world_from_world per keyframe (rows 0..F-1) and the identity (row F) for the Gaussians that stay;
    # a Gaussian finds its row through a dense lookup by anchor + 1 (anchor -1 and unknown frames: row F).
    stacked = [torch.stack([poses[f] for f in frames]).to(device, torch.float64) for poses in (before, after)]
    moves = (invert_rigid(stacked[1]) @ stacked[0])[:, :3, :]
    table = torch.cat([moves, torch.eye(4, dtype=torch.float64, device=device)[None, :3, :]]).to(gmap.dtype)
    indices = torch.tensor(frames, dtype=torch.int64, device=device)
    lookup = torch.full((int(indices.max()) + 3,), len(frames), dtype=torch.int64, device=device)
    lookup[indices + 1] = torch.arange(len(frames), device=device)
    row = lookup[(anchors + 1).clamp(0, lookup.shape[0] - 1)]
    moved = row < len(frames)
    count = int(moved.sum())
    if count == 0:
        return 0
    chosen = table[row]  # the identity leaves a staying Gaussian's mean bit for bit as it was
    means = gmap.means
    means.copy_(torch.einsum("nij,nj->ni", chosen[:, :, :3], means) + chosen[:, :, 3])
    gmap.reset_moments("means", moved)
    return count
