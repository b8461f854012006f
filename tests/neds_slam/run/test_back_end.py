"""The back end in the run loop: a drift injected into tracking is taken out by the window's pose optimisation,
frames that are not keyframes follow their keyframe, and the keyframes' poses are written beside the
trajectory."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from neds_slam import datasets
from neds_slam.configs import load_config
from neds_slam.datasets import synthetic
from neds_slam.datasets.synthetic import write_synthetic_scene
from neds_slam.evaluation.trajectory import ate
from neds_slam.evaluation.trajectory_io import read_tum
from neds_slam.run import pipeline
from neds_slam.slam.back_end.window_poses import se3_exp

FRAMES = 10
TINY = {"tracking": {"iterations": 12}, "mapping": {"iterations": 30}, "keyframes": {"every": 2},
        "run": {"progress": False, "eval_stride": 5, "grid_frames": 1, "warmup": False}, "semantics": {"enabled": False}}
#: The drift added to every tracked pose: 4 mm along x per frame tracked, as a tracker with a scale bias.
DRIFT_M_PER_FRAME = 0.004
#: The tracker itself, kept before any test wraps it.
REAL_TRACK_FRAME = pipeline.track_frame


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """A 10-frame 64x48 synthetic room, written once for the module."""
    return write_synthetic_scene(tmp_path_factory.mktemp("scene"), frames=FRAMES, width=64, height=48, seed=0)


def _drifting_tracker(monkeypatch):
    """Wrap tracking so that the n-th tracked frame's pose is off by n x DRIFT_M_PER_FRAME, whatever it found."""
    real = REAL_TRACK_FRAME
    count = {"n": 0}

    def drifting(*args, **kwargs):
        result = real(*args, **kwargs)
        count["n"] += 1
        drift = se3_exp(torch.zeros(3), torch.tensor([DRIFT_M_PER_FRAME * count["n"], 0.0, 0.0]))
        return replace(result, camera_from_world=drift.to(result.camera_from_world) @ result.camera_from_world)

    monkeypatch.setattr(pipeline, "track_frame", drifting)


def _run(scene, out, monkeypatch, *, poses: bool) -> tuple[dict, np.ndarray, np.ndarray]:
    _drifting_tracker(monkeypatch)
    window_poses = {"enabled": poses, "lr_rotation": 2e-3, "lr_translation": 2e-3}
    config = load_config("synthetic", overrides={**TINY, "mapping": {**TINY["mapping"], "poses": window_poses}})
    dataset = datasets.open(scene, config.dataset)
    metrics = pipeline.run(dataset, config, out, device="cpu")
    _, estimated = read_tum(out / "trajectory_est.txt")
    return metrics, estimated, dataset.gt_world_from_camera()


def test_the_window_optimisation_takes_out_a_drift_injected_into_tracking(scene, tmp_path, monkeypatch):
    """With the tracked poses drifting 4 mm a frame, mapping with fixed poses keeps the drift in the
    trajectory; with the window's poses optimised the ATE is under half of that."""
    fixed, estimated_fixed, gt = _run(scene, tmp_path / "fixed", monkeypatch, poses=False)
    moved, estimated_moved, _ = _run(scene, tmp_path / "moved", monkeypatch, poses=True)
    fixed_ate = ate(estimated_fixed, gt).rmse_cm
    moved_ate = ate(estimated_moved, gt).rmse_cm
    assert fixed_ate > 0.8  # the drift is there without the back end
    assert moved_ate < 0.5 * fixed_ate, (moved_ate, fixed_ate)
    assert fixed["ate_rmse_cm"] == pytest.approx(fixed_ate, rel=1e-3)


def test_the_keyframes_file_lists_the_keyframes(scene, tmp_path, monkeypatch):
    """trajectory_keyframes.txt holds exactly the keyframes' entries of the trajectory (every second frame
    here), as many as metrics.json counts."""
    metrics, _, _ = _run(scene, tmp_path / "run", monkeypatch, poses=True)
    timestamps, _ = read_tum(tmp_path / "run" / "trajectory_keyframes.txt")
    all_timestamps, _ = read_tum(tmp_path / "run" / "trajectory_est.txt")
    kept = [int(np.argmin(np.abs(all_timestamps - t))) for t in timestamps]
    assert kept == list(range(0, FRAMES, 2)) and metrics["keyframes"] == len(kept)


def test_frames_between_keyframes_keep_their_offset_while_their_keyframe_moves(scene, monkeypatch):
    """In the run loop with the window's poses on, each frame that is not a keyframe ends at the pose it had
    relative to its keyframe when it was mapped, composed with that keyframe's final pose, though the
    keyframes moved after it (so the check is not vacuous)."""
    _drifting_tracker(monkeypatch)
    window_poses = {"enabled": True, "lr_rotation": 2e-3, "lr_translation": 2e-3}
    config = load_config("synthetic", overrides={**TINY, "mapping": {**TINY["mapping"], "poses": window_poses}})
    dataset = datasets.open(scene, config.dataset)
    slam = pipeline.Slam(config, torch.as_tensor(dataset.K, dtype=torch.float32))
    attached = {}
    for position in range(len(dataset)):
        slam.process(position, dataset[position])
        if position in slam.followers and position not in attached:
            reference, relative = slam.followers[position]
            attached[position] = (reference, relative.clone(), slam.poses[slam.positions.index(reference)].clone())
    assert sorted(attached) == [1, 3, 5, 7, 9]
    moved_after = 0.0
    for position, (reference, relative, reference_then) in attached.items():
        reference_now = slam.poses[slam.positions.index(reference)]
        torch.testing.assert_close(slam.poses[slam.positions.index(position)], relative @ reference_now,
                                   atol=1e-6, rtol=0)
        moved_after = max(moved_after, float((reference_now - reference_then).abs().max()))
    assert moved_after > 1e-4


def test_followers_move_with_their_keyframe():
    """Slam.apply_poses moves a keyframe's entry and every frame tied to it by the same correction."""
    config = load_config("synthetic", overrides={**TINY, "mapping": {"poses": {"enabled": True}}})
    slam = pipeline.Slam(config, torch.tensor([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]]))
    keyframe_pose = torch.eye(4)
    frame_pose = se3_exp(torch.tensor([0.0, 0.1, 0.0]), torch.tensor([0.05, 0.0, 0.0]))
    slam.positions, slam.poses = [0, 1], [keyframe_pose, frame_pose]
    slam.keyframes.keyframes = [pipeline.View(frame_index=0, color=torch.zeros(2, 2, 3), depth=torch.ones(2, 2),
                                              camera_from_world=keyframe_pose)]
    slam.follow(1, frame_pose)
    correction = se3_exp(torch.tensor([0.02, 0.0, -0.01]), torch.tensor([0.0, 0.03, 0.0]))
    slam.apply_poses({0: correction @ keyframe_pose})
    torch.testing.assert_close(slam.poses[0], correction)
    torch.testing.assert_close(slam.poses[1], frame_pose @ correction)
    torch.testing.assert_close(slam.keyframes.keyframes[0].camera_from_world, correction)


def _out_and_back(frames: int, seed: int = 0) -> np.ndarray:
    """world_from_camera [frames, 4, 4]: the room's first camera sliding 3 cm a frame sideways, then back to
    where it started (the camera returns to its start: a loop)."""
    base = ORIGINAL_PATH(1, seed=seed)[0]
    poses = []
    for k in range(frames):
        step = np.eye(4)
        step[0, 3] = 0.03 * (k if k <= frames // 2 else frames - 1 - k)
        poses.append(base @ step)
    return np.stack(poses)


ORIGINAL_PATH = synthetic.camera_trajectory


def test_a_loop_back_to_the_start_is_closed_in_the_run(tmp_path, monkeypatch):
    """A camera that returns to its start: the run closes loops to the first keyframes (verified by ICP),
    moves Gaussians with their keyframes, reports each loop, and ends within 3 mm of the truth."""
    monkeypatch.setattr(synthetic, "camera_trajectory",
                        lambda frames, seed=0, start=0, stop=None: _out_and_back(frames, seed)[start:stop])
    scene = synthetic.write_synthetic_scene(tmp_path / "loop", frames=24, width=160, height=120, seed=0)
    overrides = {**TINY, "tracking": {"iterations": 20}, "mapping": {"iterations": 15},
                 "loops": {"enabled": True, "min_separation": 4}}
    config = load_config("synthetic", overrides=overrides)
    dataset = datasets.open(scene, config.dataset)
    metrics = pipeline.run(dataset, config, tmp_path / "run", device="cpu")
    loops = metrics["loops_closed"]
    assert loops and loops[-1]["new"] == 22 and loops[-1]["old"] == 0  # the last keyframe back at the first
    assert all(loop["inlier_fraction"] > 0.6 and loop["gaussians_moved"] > 0 for loop in loops)
    _, estimated = read_tum(tmp_path / "run" / "trajectory_est.txt")
    end_error_cm = 100 * np.linalg.norm(estimated[-1][:3, 3] - dataset.gt_world_from_camera()[-1][:3, 3])
    assert end_error_cm < 0.3



def test_refused_loop_candidates_are_kept_for_the_report():
    """Each candidate refused at verification is kept (for metrics.json's loop_refusals); a keyframe that
    found no candidate at all adds nothing."""
    config = load_config("synthetic", overrides={**TINY, "loops": {"enabled": True}})
    slam = pipeline.Slam(config, torch.tensor([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]]))

    class Detector:
        last_refusals: list = []

        def add(self, view):
            pass

        def detect(self, view, keyframes):
            self.last_refusals = ["keyframe 9 -> 0 (50 matches): refused by ICP, 20 % of the pixels matched (under 60 %)",
                                  "keyframe 9: no old keyframe with 40 ORB matches (best: 2 with 12)"]
            return None

    slam.loops = Detector()
    view = pipeline.View(frame_index=9, color=torch.zeros(2, 2, 3), depth=torch.ones(2, 2), camera_from_world=torch.eye(4))
    slam.close_loops(view)
    assert slam.loop_refusals == ["keyframe 9 -> 0 (50 matches): refused by ICP, 20 % of the pixels matched (under 60 %)"]
    assert slam.result().loop_refusals == slam.loop_refusals and not slam.closed_loops
