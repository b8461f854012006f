"""The concurrent (real-time) mode: tracking the next frame in a second thread while the current one is
mapped gives the sequential trajectory within tolerance, tracks against a snapshot, and checkpoints and
resumes with every frame exactly once."""

from __future__ import annotations

import threading

import numpy as np
import pytest
import torch

from neds_slam import datasets
from neds_slam.run import checkpoint
from neds_slam.run import pipeline
from neds_slam.run.concurrent import ConcurrentSteps, map_snapshot
from neds_slam.configs import load_config
from neds_slam.datasets.synthetic import write_synthetic_scene
from neds_slam.evaluation.trajectory_io import read_tum

FRAMES = 10
TINY = {"tracking": {"iterations": 20}, "mapping": {"iterations": 10}, "keyframes": {"every": 2},
        "run": {"progress": False, "eval_stride": 3, "checkpoint_every_keyframes": 0, "warmup": False},
        "semantics": {"enabled": False}}


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    return write_synthetic_scene(tmp_path_factory.mktemp("scene"), frames=FRAMES, width=64, height=48, seed=0)


def _run(scene, out, *, concurrent: bool, resume: bool = False, observer=None):
    config = load_config("synthetic", overrides={**TINY, "run": {**TINY["run"], "concurrent": concurrent}})
    return pipeline.run(datasets.open(scene, config.dataset), config, out, device="cpu", resume=resume,
                        observer=observer)


class _Stop(Exception):
    pass


def test_concurrent_mode_follows_the_sequential_trajectory(scene, tmp_path):
    sequential = _run(scene, tmp_path / "sequential", concurrent=False)
    concurrent = _run(scene, tmp_path / "concurrent", concurrent=True)
    _, est_sequential = read_tum(tmp_path / "sequential" / "trajectory_est.txt")
    _, est_concurrent = read_tum(tmp_path / "concurrent" / "trajectory_est.txt")
    assert est_concurrent.shape == est_sequential.shape == (FRAMES, 4, 4)
    centres = np.linalg.norm(est_concurrent[:, :3, 3] - est_sequential[:, :3, 3], axis=1)
    assert centres.max() < 0.02  # metres, every frame
    assert concurrent["ate_rmse_cm"] < 2.0 and sequential["ate_rmse_cm"] < 2.0
    assert abs(concurrent["psnr"] - sequential["psnr"]) < 1.5
    assert concurrent["frames"] == FRAMES and not concurrent["divergences"]


def test_tracking_runs_in_another_thread_on_a_snapshot_while_the_frame_before_is_mapped(scene, monkeypatch):
    """Frame t+1's tracking starts once frame t's Gaussians are added and runs in the tracking thread
    against a copy of the map, while frame t's mapping iterations run in the loop's thread."""
    config = load_config("synthetic", overrides={**TINY, "run": {**TINY["run"], "concurrent": True}})
    dataset = datasets.open(scene, config.dataset)
    slam = pipeline.Slam(config, torch.as_tensor(dataset.K, dtype=torch.float32))
    events = []
    track, map_tracked = slam.track, slam.map_tracked

    def tracking(position, frame, gaussians=None):
        events.append(("track", position, threading.current_thread().name, gaussians is None or
                       gaussians.means.data_ptr() != slam.gmap.means.data_ptr()))
        return track(position, frame, gaussians)

    def mapping(tracked, on_densified=None):
        events.append(("map start", tracked.position))
        report = map_tracked(tracked, on_densified)
        events.append(("map end", tracked.position))
        return report

    monkeypatch.setattr(slam, "track", tracking)
    monkeypatch.setattr(slam, "map_tracked", mapping)
    steps = ConcurrentSteps(slam, dataset)
    try:
        for position in range(4):
            steps.process(position, steps.frame(position))
    finally:
        steps.close()
    tracks = [e for e in events if e[0] == "track"]
    assert [e[1] for e in tracks] == [0, 1, 2, 3, 4]  # frame 4 tracked ahead, then dropped by close()
    assert all(e[2].startswith("neds-tracking") for e in tracks[1:])
    assert all(e[3] for e in tracks)  # never the live map's storage
    assert events.index(("map end", 0)) < events.index(tracks[1])  # the first frame is mapped in full first
    for position in (2, 3):  # tracking of frame t+1 begins inside frame t's mapping
        assert events.index(("map start", position - 1)) < events.index(tracks[position]) < \
            events.index(("map end", position - 1))


def test_the_snapshot_does_not_follow_the_live_map():
    from neds_slam.slam.map.gaussian_map import GaussianMap

    gmap = GaussianMap(0, device="cpu")
    gmap.append(torch.rand(5, 3), torch.full((5,), 0.05), torch.full((5,), 0.5), torch.rand(5, 3))
    snapshot = map_snapshot(gmap.render_tensors())
    before = snapshot.means.clone()
    with torch.no_grad():
        gmap.means.add_(1.0)
    assert torch.equal(snapshot.means, before)


def test_an_error_between_frames_checkpoints_exactly_the_frames_done_and_resumes(scene, tmp_path):
    """An error after frame 5 (here the observer's) while frame 6 is being tracked ahead: the checkpoint
    holds frames 0-5 only, and --resume finishes with one pose per frame."""
    def observer(slam, report, frame):
        if report.position == 5:
            raise _Stop

    out = tmp_path / "run"
    with pytest.raises(_Stop):
        _run(scene, out, concurrent=True, observer=observer)
    state = checkpoint.load_checkpoint(out / "checkpoint.pt")
    assert state["next_position"] == 6 and state["slam"]["positions"] == list(range(6))
    metrics = _run(scene, out, concurrent=True, resume=True)
    assert metrics["frames"] == FRAMES and metrics["ate_frames"] == FRAMES
    _, est = read_tum(out / "trajectory_est.txt")
    assert est.shape == (FRAMES, 4, 4) and np.isfinite(est).all()


class _Slam:
    """Just what ConcurrentSteps reads of a Slam before it tracks anything."""

    device = torch.device("cpu")


@pytest.mark.parametrize("stop", [KeyboardInterrupt, SystemExit])
def test_closing_passes_on_a_stop_raised_in_the_tracking_thread(stop):
    """A KeyboardInterrupt or SystemExit of a frame tracked ahead is not swallowed when the steps close:
    it reaches the loop's thread. An ordinary error there is dropped (its frame is tracked again)."""
    steps = ConcurrentSteps(_Slam(), dataset=[])

    def raising(error):
        raise error

    steps.ahead = (1, None, steps.pool.submit(raising, stop()))
    with pytest.raises(stop):
        steps.close()
    steps = ConcurrentSteps(_Slam(), dataset=[])
    steps.ahead = (1, None, steps.pool.submit(raising, RuntimeError("tracked again later")))
    steps.close()
    assert steps.ahead is None


def test_a_keyboard_interrupt_in_the_tracking_thread_stops_the_run_like_ctrl_c(tmp_path, monkeypatch):
    """Tracking frame 2 ahead raises KeyboardInterrupt in the tracking thread: the run stops with it, as
    Ctrl-C stops it, at the end of frame 1 with a checkpoint of frames 0-1 (which --resume continues, as
    test_an_error_between_frames_checkpoints_exactly_the_frames_done_and_resumes shows)."""
    small = write_synthetic_scene(tmp_path / "scene", frames=4, width=32, height=24, seed=0)
    track = pipeline.Slam.track

    def tracking(slam, position, frame, gaussians=None):
        if position == 2 and threading.current_thread().name.startswith("neds-tracking"):
            raise KeyboardInterrupt
        return track(slam, position, frame, gaussians)

    monkeypatch.setattr(pipeline.Slam, "track", tracking)
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        _run(small, out, concurrent=True)
    state = checkpoint.load_checkpoint(out / "checkpoint.pt")
    assert state["next_position"] == 2 and state["slam"]["positions"] == [0, 1]


def test_a_keyboard_interrupt_in_mapping_stops_the_run_with_the_tracking_thread(tmp_path, monkeypatch):
    """Mapping frame 1 raises KeyboardInterrupt while frame 2 is tracked ahead: the run stops with it, and
    no tracking thread is left running."""
    small = write_synthetic_scene(tmp_path / "scene", frames=3, width=32, height=24, seed=0)
    map_tracked = pipeline.Slam.map_tracked

    def mapping(slam, tracked, on_densified=None):
        def densified(gmap):
            on_densified(gmap)
            raise KeyboardInterrupt

        return map_tracked(slam, tracked, densified if tracked.position == 1 else on_densified)

    monkeypatch.setattr(pipeline.Slam, "map_tracked", mapping)
    with pytest.raises(KeyboardInterrupt):
        _run(small, tmp_path / "run", concurrent=True)
    assert not [t for t in threading.enumerate() if t.name.startswith("neds-tracking")]
