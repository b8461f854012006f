"""The keyframe pose graph (gtsam): a drifting square loop closed by one loop edge comes back to the truth,
the fixed node stays, and a bad graph is refused with the node named."""

import math

import numpy as np
import pytest

pytest.importorskip("gtsam")

from neds_slam.slam.back_end.pose_graph import LoopClosureError, PoseEdge, optimise_pose_graph  # noqa: E402


def _yaw(angle: float, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    """[4, 4] a rotation about the camera's y axis (down: a turn to the side) and a translation."""
    c, s = math.cos(angle), math.sin(angle)
    pose = np.eye(4)
    pose[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    pose[:3, 3] = translation
    return pose


def _square(per_side: int = 6, side_m: float = 2.0) -> dict[int, np.ndarray]:
    """camera_from_world of keyframes walking a square and turning 90 degrees at each corner, back to the start;
    keyframe k has frame index 10 k (the graph's nodes are frame indices, not positions)."""
    poses, world_from_camera = {}, np.eye(4)
    step = _yaw(0.0, (0.0, 0.0, side_m / per_side))  # forward along the camera's z
    for k in range(4 * per_side):
        poses[10 * k] = np.linalg.inv(world_from_camera)
        world_from_camera = world_from_camera @ (_yaw(math.pi / 2) if (k + 1) % per_side == 0 else np.eye(4)) @ step
    return poses


def _relative(poses, first, second):
    return poses[second] @ np.linalg.inv(poses[first])


def _errors(estimate, truth):
    """Per node (translation metres, rotation degrees) of estimate against truth (camera centres, rotations)."""
    out = {}
    for k in truth:
        delta = estimate[k] @ np.linalg.inv(truth[k])
        centre = np.linalg.inv(estimate[k])[:3, 3] - np.linalg.inv(truth[k])[:3, 3]
        angle = math.degrees(math.acos(np.clip((np.trace(delta[:3, :3]) - 1) / 2, -1, 1)))
        out[k] = (float(np.linalg.norm(centre)), angle)
    return out


def _drifting_graph(truth):
    """Odometry with a known drift (each step 2 % too long and turned 0.3 degrees too far), the chained start
    poses it gives, and a loop edge last -> first with the true relative pose."""
    nodes = sorted(truth)
    drift = _yaw(math.radians(0.3))
    start, edges = {nodes[0]: truth[nodes[0]]}, []
    for a, b in zip(nodes, nodes[1:]):
        true = _relative(truth, a, b)
        measured = drift @ true
        measured[:3, 3] *= 1.02
        edges.append(PoseEdge(a, b, measured, 0.01, 0.01))
        start[b] = measured @ start[a]
    loop = PoseEdge(nodes[0], nodes[-1], _relative(truth, nodes[0], nodes[-1]), 0.005, 0.005)
    return start, edges, loop


def test_a_loop_edge_brings_a_drifting_square_back_to_the_truth():
    """Chained drifting odometry ends 19 cm and 7 degrees off; with one true loop edge the optimised graph
    has every node within 6 cm and 0.5 degrees of the truth (the 2 % scale drift spread over the loop), the
    last node within 5 mm, and the fixed first node where it was."""
    truth = _square()
    start, edges, loop = _drifting_graph(truth)
    nodes = sorted(truth)
    before = _errors(start, truth)
    assert before[nodes[-1]][0] > 0.15 and before[nodes[-1]][1] > 5.0  # the drift this test removes
    result = optimise_pose_graph(start, edges + [loop], fixed=nodes[0])
    after = _errors(result, truth)
    assert set(result) == set(truth) and all(r.dtype == np.float64 and r.shape == (4, 4) for r in result.values())
    assert max(t for t, _ in after.values()) < 0.06 and max(a for _, a in after.values()) < 0.5
    assert after[nodes[-1]][0] < 0.005
    np.testing.assert_allclose(result[nodes[0]], start[nodes[0]], atol=1e-9)


def test_without_the_loop_edge_the_drift_stays():
    """The odometry alone is already consistent with the chained start: optimising it moves nothing, so the
    correction above is the loop edge's doing."""
    truth = _square()
    start, edges, _ = _drifting_graph(truth)
    result = optimise_pose_graph(start, edges, fixed=min(truth))
    for k in truth:
        np.testing.assert_allclose(result[k], start[k], atol=1e-6)


def test_a_graph_naming_a_missing_node_is_refused():
    """An edge or a fixed node that is not among the poses is refused with the node named."""
    poses = {0: np.eye(4), 5: np.eye(4)}
    with pytest.raises(LoopClosureError, match="node 7"):
        optimise_pose_graph(poses, [PoseEdge(0, 7, np.eye(4), 0.01, 0.01)], fixed=0)
    with pytest.raises(LoopClosureError, match="fixed: node 3"):
        optimise_pose_graph(poses, [], fixed=3)
    with pytest.raises(LoopClosureError, match="rigid"):
        optimise_pose_graph(poses, [PoseEdge(0, 5, 2 * np.eye(4), 0.01, 0.01)], fixed=0)


def test_without_gtsam_the_error_names_the_extra(without_gtsam):
    """Where gtsam is not installed, optimising says in one line which extra to install."""
    with pytest.raises(LoopClosureError, match=r'pip install "wsplat-neds-slam\[loops\]"'):
        optimise_pose_graph({0: np.eye(4)}, [], fixed=0)
