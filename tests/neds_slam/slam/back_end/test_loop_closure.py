"""Loop closure on the synthetic room: a true revisit after a whole orbit is accepted with the true relative
pose, look-alikes are refused with their reason, the pose graph takes the loop, and the Gaussians move
with their anchor keyframes."""

import math
from dataclasses import replace

import numpy as np
import pytest
import torch

from neds_slam.configs import LoopClosureConfig
from neds_slam.datasets.synthetic import build_room, camera_trajectory, default_intrinsics, ray_cast_view
from neds_slam.slam.back_end import loop_closure
from neds_slam.slam.back_end.loop_closure import LoopDetector, LoopEdge, close_loop, loop_graph_edges, move_gaussians
from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.slam.view import View

#: The orbit makes one turn in 360 frames: frame 360 comes back 9 cm and 6 degrees from frame 0.
REVISIT = 360
KEYFRAMES = (0, 90, 180, 270, 340, REVISIT)
CONFIG = LoopClosureConfig(min_separation=3)


def _turn(angle_deg: float, translation) -> np.ndarray:
    """[4, 4] a turn about the camera's y axis and a translation: the drift applied to a tracked pose."""
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    transform = np.eye(4)
    transform[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    transform[:3, 3] = translation
    return transform


def _errors(estimate: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """(translation metres, rotation degrees) of estimate @ inv(truth)."""
    delta = estimate @ np.linalg.inv(truth)
    return float(np.linalg.norm(delta[:3, 3])), math.degrees(math.acos(np.clip((np.trace(delta[:3, :3]) - 1) / 2, -1, 1)))


@pytest.fixture(scope="module")
def room():
    """K [3, 3], the true camera_from_world per keyframe, and the ray-cast keyframes of the synthetic room
    (320 x 240) at their true poses, but frame 360 tracked with a drift of 13 cm and 2 degrees."""
    scene, trajectory = build_room(0), camera_trajectory(REVISIT + 1)
    camera = default_intrinsics(320, 240)
    K = np.array([[camera.fx, 0, camera.cx], [0, camera.fy, camera.cy], [0, 0, 1]])
    truth, views = {}, []
    for index in KEYFRAMES:
        rendered = ray_cast_view(scene, K, trajectory[index], 320, 240)
        truth[index] = np.linalg.inv(trajectory[index])
        tracked = _turn(2.0, (0.12, -0.03, 0.05)) @ truth[index] if index == REVISIT else truth[index]
        views.append(View(frame_index=index, color=torch.from_numpy(rendered.color),
                          depth=torch.from_numpy(rendered.depth.astype(np.float32)),
                          camera_from_world=torch.from_numpy(tracked).float()))
    elsewhere = ray_cast_view(scene, K, camera_trajectory(REVISIT + 1)[135], 320, 240).depth
    return torch.from_numpy(K).float(), truth, views, torch.from_numpy(elsewhere.astype(np.float32))


def _detect(K, keyframes, config=CONFIG):
    detector = LoopDetector(config, K)
    for view in keyframes:
        detector.add(view)
    return detector.detect(keyframes[-1], keyframes), detector.last_refusals


def test_a_true_revisit_is_accepted_with_the_true_relative_pose(room):
    """The keyframe of frame 360 finds frame 0 (not the nearer but too recent 340), and the measured
    new_from_old is within 2 mm and 0.1 degrees of the true one though the tracked pose is 13 cm off. The
    symmetric room's far side (frame 180) matches and fits the depth too, but is refused for the 3 m
    correction it would make."""
    K, truth, views, _ = room
    loop, refusals = _detect(K, views)
    assert loop is not None, refusals
    assert (loop.old, loop.new) == (0, REVISIT)
    assert len(refusals) == 1 and refusals[0].startswith(f"keyframe {REVISIT} -> 180 ")
    assert "would move the keyframe" in refusals[0]
    assert loop.matches >= CONFIG.min_matches and loop.inlier_fraction >= CONFIG.min_inlier_fraction
    assert loop.rms_m <= CONFIG.max_rms_m
    translation, angle = _errors(loop.new_from_old, truth[REVISIT] @ np.linalg.inv(truth[0]))
    assert translation < 0.002 and angle < 0.1
    tracked = views[-1].camera_from_world.double().numpy() @ np.linalg.inv(truth[0])
    assert _errors(tracked, truth[REVISIT] @ np.linalg.inv(truth[0]))[0] > 0.1  # what the loop corrects


def test_the_same_picture_on_another_geometry_is_refused(room):
    """Frame 0's colour over the depth of another place matches the new keyframe's ORB features as well as
    the true revisit does, but its 3-D points agree on no rigid motion: refused, with the count said."""
    K, _, views, elsewhere = room
    look_alike = replace(views[0], depth=elsewhere)
    loop, refusals = _detect(K, [look_alike, *views[1:]])
    assert loop is None
    (reason,) = [r for r in refusals if r.startswith(f"keyframe {REVISIT} -> 0 ")]
    matches = int(reason.split("(")[1].split(" ")[0])
    assert matches >= CONFIG.min_matches  # retrieval alone would have taken it
    assert "agree on one rigid motion" in reason


def test_the_depth_check_refuses_a_look_alike_the_rigid_start_lets_through(room, monkeypatch):
    """With the rigid start's inlier test turned off the look-alike reaches ICP, which refuses it: the
    depth images do not agree (too few pixels match)."""
    K, _, views, elsewhere = room
    monkeypatch.setattr(loop_closure, "MIN_RIGID_INLIERS", 3)
    monkeypatch.setattr(loop_closure, "MIN_RIGID_FRACTION", 0.0)
    loop, refusals = _detect(K, [replace(views[0], depth=elsewhere), *views[1:]])
    assert loop is None
    (reason,) = [r for r in refusals if r.startswith(f"keyframe {REVISIT} -> 0 ")]
    assert "refused by ICP" in reason and "of the pixels matched" in reason


def test_a_loop_that_would_move_the_keyframe_too_far_is_refused(room):
    """The true place, but tracked 85 cm away: the geometry agrees, yet a correction beyond max_correction_m
    is more likely a look-alike than drift, so it is refused with the distance."""
    K, truth, views, _ = room
    far = replace(views[-1], camera_from_world=torch.from_numpy(_turn(0.0, (0.8, 0.0, 0.3)) @ truth[REVISIT]).float())
    loop, refusals = _detect(K, [*views[:-1], far])
    assert loop is None
    assert any(r.startswith(f"keyframe {REVISIT} -> 0 ") and "would move the keyframe" in r for r in refusals)
    accepted, _ = _detect(K, [*views[:-1], far], replace(CONFIG, max_correction_m=1.5))
    assert accepted is not None and accepted.old == 0


def test_recent_keyframes_are_no_candidates(room):
    """Keyframes closer than min_separation (in keyframes) are never verified, however alike."""
    K, _, views, _ = room
    loop, refusals = _detect(K, [views[0], views[4], views[5]])
    assert loop is None and refusals == [f"keyframe {REVISIT}: no keyframe 3 or more keyframes older"]


def _chain(count: int, drift_deg: float):
    """Views (pose only; 2 x 2 images) of a camera stepping 20 cm forward and turning 360 / count degrees per
    keyframe, the true poses, and the tracked ones with `drift_deg` of extra turn per step."""
    true_step, tracked_step = _turn(360.0 / count, (0, 0, 0.2)), _turn(360.0 / count + drift_deg, (0, 0, 0.2))
    truth, tracked = [np.eye(4)], [np.eye(4)]
    for _ in range(count - 1):
        truth.append(true_step @ truth[-1])
        tracked.append(tracked_step @ tracked[-1])
    views = [View(frame_index=5 * k, color=torch.zeros(2, 2, 3), depth=torch.ones(2, 2),
                  camera_from_world=torch.from_numpy(pose).float()) for k, pose in enumerate(tracked)]
    return views, truth


def test_close_loop_brings_the_drifting_end_back():
    """A circle of 12 keyframes tracked with 2 degrees per step of extra turn, closed by a true loop edge from
    the first to the last: the last keyframe goes from 15 cm and 22 degrees off to within 5 mm and 1 degree,
    the first stays, and the poses come back float32 for every keyframe."""
    pytest.importorskip("gtsam")
    views, truth = _chain(12, 2.0)
    loop = LoopEdge(0, 55, truth[-1] @ np.linalg.inv(truth[0]), 100, 0.9, 0.001)
    edges = loop_graph_edges(views, loop, CONFIG)
    assert [(e.first, e.second) for e in edges] == [(5 * k, 5 * k + 5) for k in range(11)] + [(0, 55)]
    assert edges[-1].sigma_translation == CONFIG.loop_sigma_translation
    assert edges[0].sigma_rotation == CONFIG.odometry_sigma_rotation
    before = _errors(views[-1].camera_from_world.double().numpy(), truth[-1])
    after = close_loop(views, loop, CONFIG)
    assert set(after) == {v.frame_index for v in views} and all(p.dtype == torch.float32 for p in after.values())
    corrected = _errors(after[55].double().numpy(), truth[-1])
    assert before[0] > 0.1 and before[1] > 20.0 and corrected[0] < 0.005 and corrected[1] < 1.0
    torch.testing.assert_close(after[0], views[0].camera_from_world, atol=1e-6, rtol=0)


def test_move_gaussians_moves_exactly_the_anchored_ones(device):
    """Gaussians anchored to a keyframe in both dicts move by inv(after) @ before (their camera-frame point
    is kept), others stay; radii are unchanged and only the moved rows lose their Adam moments of means."""
    generator = torch.Generator().manual_seed(0)
    gmap = GaussianMap(device=device, with_anchors=True)
    gmap.append(torch.randn(6, 3, generator=generator).to(device), torch.full((6,), 0.05, device=device),
                torch.full((6,), 0.5, device=device), torch.rand(6, 3, generator=generator).to(device),
                anchors=torch.tensor([0, 0, 5, 7, -1, 5], device=device))
    gmap.adam_step({"means": torch.ones(6, 3, device=device), "colors": torch.ones(6, 3, device=device)},
                   {"means": 0.01, "colors": 0.01})
    means, radii = gmap.means.clone(), gmap.radii.clone()
    before = {f: torch.from_numpy(_turn(10.0 * f, (0.1 * f, 0, 0))).float().to(device) for f in (0, 5, 7)}
    after = {f: torch.from_numpy(_turn(3.0, (0, 0.2, 0)) @ _turn(10.0 * f, (0.1 * f, 0, 0))).float().to(device)
             for f in (0, 5, 9)}
    assert move_gaussians(gmap, before, after) == 4
    for row, frame in enumerate([0, 0, 5, 7, -1, 5]):
        if frame in (0, 5):
            world_from_world = torch.linalg.inv(after[frame]) @ before[frame]
            expected = world_from_world[:3, :3] @ means[row] + world_from_world[:3, 3]
            # The point is where the keyframe's camera saw it: the same camera-frame coordinates
            torch.testing.assert_close((after[frame][:3, :3] @ gmap.means[row] + after[frame][:3, 3]),
                                       before[frame][:3, :3] @ means[row] + before[frame][:3, 3], atol=1e-5, rtol=0)
            torch.testing.assert_close(gmap.means[row], expected, atol=1e-5, rtol=0)
        else:
            assert torch.equal(gmap.means[row], means[row])  # bit for bit
    torch.testing.assert_close(gmap.radii, radii)
    moved = torch.tensor([True, True, True, False, False, True], device=device)
    exp_avg = gmap._store["exp_avg/means"][:6]
    assert exp_avg[moved].abs().sum() == 0 and (exp_avg[~moved].abs().sum(dim=1) > 0).all()
    assert (gmap._store["exp_avg/colors"][:6].abs().sum(dim=1) > 0).all()
    with pytest.raises(ValueError, match="anchors"):
        move_gaussians(GaussianMap(device=device), before, after)


def test_a_keyframe_the_closure_left_in_place_keeps_its_gaussians_and_their_moments():
    """A keyframe in both dicts with the same pose (the fixed first keyframe) moves nothing: its Gaussians
    are not counted as moved and keep their Adam moments; a moved keyframe's are."""
    gmap = GaussianMap(with_anchors=True)
    gmap.append(torch.zeros(4, 3), torch.full((4,), 0.05), torch.full((4,), 0.5), torch.full((4, 3), 0.5),
                anchors=torch.tensor([0, 0, 3, 3]))
    gmap.adam_step({"means": torch.ones(4, 3)}, {"means": 0.01})
    still = torch.eye(4)
    moved = torch.from_numpy(_turn(2.0, (0.05, 0, 0))).float()
    assert move_gaussians(gmap, {0: still, 3: still}, {0: still.clone(), 3: moved}) == 2
    exp_avg = gmap._store["exp_avg/means"][:4]
    assert (exp_avg[:2].abs().sum(dim=1) > 0).all() and exp_avg[2:].abs().sum() == 0


def test_a_detector_without_gtsam_is_refused_before_any_frame(without_gtsam):
    """Loop closure without gtsam fails when the detector is made (before a run's first frame), as a user
    error naming loops.enabled and the extra, not at the first verified loop."""
    from neds_slam.common.errors import UserError

    with pytest.raises(UserError, match=r'^loops.enabled: .*pip install "wsplat-neds-slam\[loops\]"'):
        LoopDetector(LoopClosureConfig(enabled=True), torch.eye(3))


def test_a_second_closure_keeps_the_first_loop():
    """Loops closed before stay edges of the graph: after a second closure the first loop's measured relative
    pose still holds (within 2 mm), where a graph of the new loop alone lets it go."""
    pytest.importorskip("gtsam")
    views, truth = _chain(12, 2.0)
    first = LoopEdge(0, 30, truth[6] @ np.linalg.inv(truth[0]), 100, 0.9, 0.001)
    after_first = close_loop(views, first, CONFIG)
    views = [replace(v, camera_from_world=after_first[v.frame_index]) for v in views]
    second = LoopEdge(20, 55, truth[-1] @ np.linalg.inv(truth[4]), 100, 0.9, 0.001)

    def first_loop_error(poses) -> float:
        measured = poses[30].double().numpy() @ np.linalg.inv(poses[0].double().numpy())
        return _errors(measured, first.new_from_old)[0]

    assert first_loop_error(after_first) < 0.002
    kept = close_loop(views, second, CONFIG, earlier=[first])
    forgotten = close_loop(views, second, CONFIG)
    assert first_loop_error(kept) < 0.002 < first_loop_error(forgotten)
    edges = loop_graph_edges(views, second, CONFIG, earlier=[first])
    assert [(e.first, e.second) for e in edges[-2:]] == [(0, 30), (20, 55)]
