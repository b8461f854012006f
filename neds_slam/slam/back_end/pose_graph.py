"""The keyframe pose graph: keyframe poses as nodes, measured relative poses as edges, optimised with gtsam.

Odometry edges join consecutive keyframes with the relative pose tracking gave them; a loop edge joins a
keyframe to one seen long before with the relative pose loop verification measured. Levenberg-Marquardt on
Pose3 spreads the loop's disagreement with the odometry over the chain, each edge weighted by its standard
deviations; one node is held fixed, since relative poses leave the whole graph free to move.

gtsam is an optional dependency (`pip install "wsplat-neds-slam[loops]"`): it is imported when a loop
detector is made (before a run's first frame) and when a graph is optimised, so neds_slam imports without it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from neds_slam.common.errors import UserError

#: What a missing gtsam says: the one-line fix.
GTSAM_MISSING = 'loops.enabled: loop closure needs gtsam: pip install "wsplat-neds-slam[loops]"'


def require_gtsam():
    """The gtsam module; LoopClosureError naming the extra to install when it is missing."""
    try:
        import gtsam
    except ImportError:
        raise LoopClosureError(GTSAM_MISSING) from None
    return gtsam


class LoopClosureError(UserError, RuntimeError):
    """Loop closure cannot run (its optional dependency is missing) or was given an impossible graph."""


@dataclass(frozen=True)
class PoseEdge:
    """One measured relative pose between two keyframes.

    Attributes:
        first: frame index (dataset position) of a keyframe.
        second: frame index of another keyframe.
        second_from_first: [4, 4] float64 camera_from_world[second] @ inv(camera_from_world[first]).
        sigma_rotation: standard deviation of each rotation component, radians.
        sigma_translation: standard deviation of each translation component, metres.
    """

    first: int
    second: int
    second_from_first: np.ndarray
    sigma_rotation: float
    sigma_translation: float


def optimise_pose_graph(camera_from_world: dict[int, np.ndarray], edges: Sequence[PoseEdge], *,
                        fixed: int) -> dict[int, np.ndarray]:
    """The nodes' poses that best agree with the edges (Levenberg-Marquardt), `fixed` held where it is.

    Args:
        camera_from_world: frame index -> [4, 4] the node's current pose (the optimisation's start).
        edges: the measured relative poses; each names two nodes of `camera_from_world`.
        fixed: the node held at its current pose (a hard prior): the gauge.

    Returns:
        Every node's optimised camera_from_world, float64 [4, 4].

    Raises:
        LoopClosureError: gtsam is not installed, or an edge or `fixed` names a node that is not there.
    """
    gtsam = require_gtsam()
    poses = {int(k): _checked_pose(f"camera_from_world[{k}]", v) for k, v in camera_from_world.items()}
    if fixed not in poses:
        raise LoopClosureError(f"fixed: node {fixed} is not in camera_from_world")
    graph = gtsam.NonlinearFactorGraph()
    start = gtsam.Values()
    for node, pose in poses.items():
        start.insert(node, _to_gtsam(gtsam, pose))
    graph.add(gtsam.PriorFactorPose3(fixed, _to_gtsam(gtsam, poses[fixed]), gtsam.noiseModel.Constrained.All(6)))
    for edge in edges:
        for end in (edge.first, edge.second):
            if end not in poses:
                raise LoopClosureError(f"edge {edge.first} -> {edge.second}: node {end} is not in camera_from_world")
        measured = _checked_pose(f"edge {edge.first} -> {edge.second}", edge.second_from_first)
        # gtsam's between(a, b) is world_from_a^-1 @ world_from_b = a_from_b, which is first_from_second here.
        first_from_second = np.linalg.inv(measured)
        sigmas = np.array([edge.sigma_rotation] * 3 + [edge.sigma_translation] * 3)  # Pose3's tangent: rotation first
        graph.add(gtsam.BetweenFactorPose3(edge.first, edge.second, gtsam.Pose3(first_from_second),
                                           gtsam.noiseModel.Diagonal.Sigmas(sigmas)))
    result = gtsam.LevenbergMarquardtOptimizer(graph, start, gtsam.LevenbergMarquardtParams()).optimize()
    return {node: _from_gtsam(result.atPose3(node)) for node in poses}


def _to_gtsam(gtsam, camera_from_world: np.ndarray):
    """gtsam's node value: the camera's pose in the world (world_from_camera), the one place the frames flip."""
    return gtsam.Pose3(np.linalg.inv(camera_from_world))


def _from_gtsam(world_from_camera) -> np.ndarray:
    """camera_from_world [4, 4] float64 of a gtsam Pose3 node value."""
    return np.linalg.inv(np.asarray(world_from_camera.matrix(), dtype=np.float64))


def _checked_pose(name: str, pose: np.ndarray) -> np.ndarray:
    """`pose` as a float64 [4, 4] rigid transform, with an error naming it otherwise."""
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise LoopClosureError(f"{name}: expected a finite [4, 4] transform, got shape {list(pose.shape)}")
    rotation = pose[:3, :3]
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-4) or not np.allclose(pose[3], [0, 0, 0, 1]):
        raise LoopClosureError(f"{name}: not a rigid transform (rotation not orthonormal or last row not 0 0 0 1)")
    # A float32 pose is orthonormal to ~1e-7 only: project its rotation onto SO(3), which gtsam's Rot3 assumes.
    u, _, vt = np.linalg.svd(rotation)
    pose = pose.copy()
    pose[:3, :3] = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    return pose
