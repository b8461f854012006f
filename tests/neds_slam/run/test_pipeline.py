"""The whole pipeline on a tiny synthetic sequence: bounded ATE, a complete run folder, and resume."""

import json

import numpy as np
import pytest
import torch

from neds_slam import datasets
from neds_slam.run import checkpoint
from neds_slam.run import pipeline
from neds_slam.configs import dump_yaml, load_config
from neds_slam.common.errors import RunFolderError
from neds_slam.datasets.synthetic import write_synthetic_scene
from neds_slam.evaluation.trajectory_io import read_tum
from neds_slam.slam.map.gaussian_map import GaussianMap

FRAMES = 8
RUN_FILES = ("config.yaml", "intrinsics.json", "trajectory_est.txt", "trajectory_gt.txt", "map.pt", "metrics.json",
             "trajectory.png", "ate_per_frame.png", "renders.png", "timings.csv", "semantics.pt")
TINY = {"tracking": {"iterations": 12}, "mapping": {"iterations": 8}, "run": {"progress": False, "eval_stride": 2,
        "checkpoint_every_keyframes": 1, "grid_frames": 2}, "keyframes": {"every": 2}}


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """An 8-frame 64x48 synthetic room, written once for the module."""
    return write_synthetic_scene(tmp_path_factory.mktemp("scene"), frames=FRAMES, width=64, height=48, seed=0)


def _run(scene, out, resume=False):
    config = load_config("synthetic", overrides=TINY)
    return pipeline.run(datasets.open(scene, config.dataset), config, out, device="cpu", resume=resume)


def _assert_complete(out):
    for name in RUN_FILES:
        assert (out / name).is_file(), name
    assert not (out / "checkpoint.pt").exists()
    _, est = read_tum(out / "trajectory_est.txt")
    assert est.shape == (FRAMES, 4, 4)
    assert GaussianMap.load(out / "map.pt").num_gaussians > 0
    intrinsics = json.loads((out / "intrinsics.json").read_text())
    assert (intrinsics["width"], intrinsics["height"]) == (64, 48)


def test_tiny_sequence_has_bounded_ate(scene, tmp_path):
    """Eight frames at 64x48 track to an ATE RMSE under 3 cm and write every run-folder file."""
    metrics = _run(scene, tmp_path / "run")
    _assert_complete(tmp_path / "run")
    saved = json.loads((tmp_path / "run" / "metrics.json").read_text())
    for key in ("ate_rmse_cm", "ate_mean_cm", "psnr", "ssim", "psnr_splatam", "ssim_splatam", "depth_l1_cm", "lpips",
                "tracking_ms_per_iter",
                "mapping_ms_per_iter", "fps", "num_gaussians", "map_mb", "gpu_peak_mb", "gpu_memory", "frames"):
        assert key in saved, key
    assert saved["frames"] == FRAMES and saved["lpips"] is None
    assert saved["gpu_memory"] is None and saved["gpu_peak_mb"] is None  # a CPU run has no GPU figures
    assert saved["warmup_seconds"] > 0  # the default warms up before the loop
    timings = (tmp_path / "run" / "timings.csv").read_text().splitlines()
    assert len(timings) == FRAMES + 1 and timings[1].startswith("0,0,,")  # frame 0 is mapped, not tracked
    assert metrics["ate_rmse_cm"] < 3.0
    assert metrics["psnr"] > 20.0
    assert saved["psnr_splatam"] >= saved["psnr"] - 1e-6  # the zeroed invalid pixels count as exact
    # The optimisation's share of the mapping time, without the window's copies and the densification.
    assert saved["mapping_densify_seconds"] > 0 and saved["mapping_window_seconds"] > 0
    assert 0 < saved["mapping_optimise_ms_per_iter"] < saved["mapping_ms_per_iter"]
    # The synthetic preset maps semantics (GT labels, simulated features): the decoded map is scored.
    assert saved["semantic_source"]["simulated"] == ["features"] and saved["miou_head"] == 1.0
    assert saved["miou"] > 0.5 and saved["scff_ms_per_keyframe"] > 0


def test_semantics_off_writes_no_semantic_outputs(scene, tmp_path):
    """With semantics disabled the map has no codes, and there is neither semantics.pt nor an mIoU."""
    config = load_config("synthetic", overrides={**TINY, "semantics": {"enabled": False}})
    metrics = pipeline.run(datasets.open(scene, config.dataset), config, tmp_path / "run", device="cpu")
    assert not (tmp_path / "run" / "semantics.pt").exists() and "miou" not in metrics
    assert "view_checks" not in metrics
    assert GaussianMap.load(tmp_path / "run" / "map.pt").feature_dim == 0


@pytest.mark.parametrize("method", ["vcvp", "rcvp"])
def test_view_pruning_runs_once_per_keyframe(scene, tmp_path, method):
    """With VCVP or RCVP on, every keyframe's mapping call runs the check (and no other call does); its
    cost and outliers are reported; without it the metrics carry none of them."""
    overrides = {**TINY, "semantics": {"enabled": False}, "run": {**TINY["run"], "warmup": False},
                 "pruning": {"views": {"method": method, "keyframes": 3}}}
    config = load_config("synthetic", overrides=overrides)
    metrics = pipeline.run(datasets.open(scene, config.dataset), config, tmp_path / "run", device="cpu")
    assert metrics["view_checks"] == FRAMES // 2  # keyframes.every = 2, the first frame included
    assert metrics["view_check_ms_per_keyframe"] > 0 and isinstance(metrics["view_outliers"], int)
    assert metrics["ate_rmse_cm"] < 3.0


class _Killed(Exception):
    """Stands in for the process being killed."""


def test_resume_after_interruption(scene, tmp_path, monkeypatch):
    """A run killed after frame 5 resumes from its checkpoint, redoes at most the frames since, and completes."""
    out = tmp_path / "run"
    original = pipeline.Slam.process
    processed = []

    def killed_after_five(self, position, frame):
        if position == 5:
            raise _Killed
        processed.append(position)
        return original(self, position, frame)

    monkeypatch.setattr(pipeline.Slam, "process", killed_after_five)
    with pytest.raises(_Killed):
        _run(scene, out)
    assert (out / "checkpoint.pt").is_file() and not (out / "metrics.json").exists()
    monkeypatch.setattr(pipeline.Slam, "process", lambda self, p, f: (processed.append(p), original(self, p, f))[1])
    metrics = _run(scene, out, resume=True)
    _assert_complete(out)
    resumed_from = processed[5]
    assert 0 < resumed_from <= 5 and processed[6:] == list(range(resumed_from + 1, FRAMES))
    assert metrics["frames"] == FRAMES and np.isfinite(metrics["ate_rmse_cm"])


def test_resume_refuses_a_different_config(scene, tmp_path, monkeypatch):
    """Resuming a checkpoint under another config fails instead of mixing two experiments."""
    from neds_slam.run.checkpoint import CheckpointError

    out = tmp_path / "run"
    original = pipeline.Slam.process

    def killed_at_four(self, position, frame):
        if position == 4:
            raise _Killed
        return original(self, position, frame)

    monkeypatch.setattr(pipeline.Slam, "process", killed_at_four)
    with pytest.raises(_Killed):
        _run(scene, out)
    config = load_config("synthetic", overrides={**TINY, "tracking": {"iterations": 13}})
    with pytest.raises(RunFolderError, match=r"config.yaml: .*different config \(tracking.iterations: 12 -> 13\)"):
        pipeline.run(datasets.open(scene, config.dataset), config, out, resume=True)
    # The checkpoint itself refuses too, for a caller that gets past the folder's check.
    with pytest.raises(CheckpointError, match="different config"):
        checkpoint.load_checkpoint(out / "checkpoint.pt", expected_config_yaml=dump_yaml(config))


def test_diverged_frame_is_not_mapped(scene):
    """A frame whose tracking diverges adds no Gaussians and no keyframe; its fallback pose is kept."""
    overrides = {**TINY, "tracking": {"iterations": 12, "divergence_translation_m": 1e-9}, "keyframes": {"every": 1}}
    config = load_config("synthetic", overrides=overrides)
    dataset = datasets.open(scene, config.dataset)
    K = torch.as_tensor(dataset.K, dtype=torch.float32)
    slam = pipeline.Slam(config, K)
    slam.process(0, dataset[0])
    gaussians, keyframes = slam.gmap.num_gaussians, len(slam.keyframes.keyframes)
    report = slam.process(1, dataset[1])
    assert report.diverged is not None and slam.divergences and slam.divergences[0][0] == 1
    assert slam.gmap.num_gaussians == gaussians
    assert len(slam.keyframes.keyframes) == keyframes
    assert len(slam.poses) == 2 and slam.world_is_ground_truth


def test_splatam_variant_is_null_outside_the_ground_truth_world():
    """SplaTAM's ATE variant is reported only when the estimate starts in the ground truth's world."""
    from neds_slam.run.report import trajectory_summary

    gt = np.repeat(np.eye(4)[None], 5, axis=0)
    gt[:, 0, 3] = np.linspace(0, 1, 5)
    assert trajectory_summary(gt, gt, same_world=True)["ate_splatam_mean_cm"] == pytest.approx(0.0, abs=1e-9)
    assert trajectory_summary(gt, gt, same_world=False)["ate_splatam_mean_cm"] is None


def test_keyframes_are_mapped_between_mapping_frames(scene):
    """With mapping every 2nd frame and a keyframe every 3rd, frame 3 (a keyframe) is mapped too, and frames
    that are neither are not."""
    overrides = {**TINY, "mapping": {"iterations": 2, "every": 2}, "keyframes": {"every": 3}}
    config = load_config("synthetic", overrides=overrides)
    dataset = datasets.open(scene, config.dataset)
    slam = pipeline.Slam(config, torch.as_tensor(dataset.K, dtype=torch.float32))
    for position in range(5):
        slam.process(position, dataset[position])
    mapped = [row["position"] for row in slam.timers.per_frame if row["mapping_iterations"] > 0]
    assert mapped == [0, 2, 3, 4]
    assert [view.frame_index for view in slam.keyframes.keyframes] == [0, 3]


def test_scene_radius_grows_with_the_mapped_frames():
    """A first frame that sees only a wall 0.4 m away sets a 0.2 m scene radius; when the far half of the
    room (4 m) comes into view, its new Gaussians (8 cm wide at focal 50 px) survive the size rule, which a
    radius frozen at the first frame (limit 2 cm) would have pruned."""
    from neds_slam.datasets.base import Frame
    from tests.neds_slam.slam_scenes import intrinsics, texture

    width, height = 32, 24
    K = intrinsics(width, height)
    overrides = {"tracking": {"iterations": 0}, "mapping": {"iterations": 2}, "keyframes": {"every": 1},
                 "run": {"progress": False}}
    slam = pipeline.Slam(load_config("synthetic", overrides=overrides), K)

    def frame(index: int, far_depth: float) -> Frame:
        depth = torch.full((height, width), 0.4)
        depth[:, width // 2:] = far_depth
        v, u = torch.meshgrid(torch.arange(height, dtype=torch.float32), torch.arange(width, dtype=torch.float32),
                              indexing="ij")
        points = torch.stack([(u - K[0, 2]) / K[0, 0] * depth, (v - K[1, 2]) / K[1, 1] * depth, depth], dim=-1)
        color = texture(points.reshape(-1, 3)).reshape(height, width, 3)
        return Frame(index, index / 30, color.numpy(), depth.numpy(), None, K.double().numpy(), np.eye(4), True)

    slam.process(0, frame(0, 0.0))
    assert slam.scene_radius_m == pytest.approx(0.2)
    slam.process(1, frame(1, 4.0))
    assert int((slam.gmap.means[:, 2] > 3.0).sum()) >= (height * width) // 2 * 0.9
    assert slam.scene_radius_m == pytest.approx(2.0)


def test_frames_without_valid_depth_are_skipped(tmp_path):
    """An all-zero first depth (and a later one) does not start the map with a 0 scene radius or crash the
    evaluation: those frames are skipped and reported, the map starts at frame 1, and every other frame
    is tracked and scored."""
    from neds_slam.datasets.image_io import write_depth

    scene = write_synthetic_scene(tmp_path / "scene", frames=6, width=64, height=48, seed=0)
    for index in (0, 3):
        write_depth(scene / "results" / f"depth{index:06d}.png", np.zeros((48, 64)), 6553.5)
    config = load_config("synthetic", overrides=TINY)
    dataset = datasets.open(scene, config.dataset)
    assert dataset.check_frames() == [0, 3]
    metrics = pipeline.run(dataset, config, tmp_path / "run", device="cpu")
    assert [s["frame"] for s in metrics["skipped_frames"]] == [0, 3]
    assert metrics["ate_frames"] == 4 and metrics["eval_frames"] == 2  # frames 1, 2, 4, 5; eval_stride 2
    assert np.isfinite(metrics["ate_rmse_cm"]) and metrics["ate_rmse_cm"] < 3.0
    timestamps, est = read_tum(tmp_path / "run" / "trajectory_est.txt")
    assert est.shape == (4, 4, 4) and np.isfinite(est).all()


def test_a_sequence_without_any_valid_depth_is_refused_before_the_run(tmp_path):
    from neds_slam.datasets import DatasetError
    from neds_slam.datasets.image_io import write_depth

    scene = write_synthetic_scene(tmp_path / "scene", frames=2, width=32, height=24, seed=0)
    for index in (0, 1):
        write_depth(scene / "results" / f"depth{index:06d}.png", np.zeros((24, 32)), 6553.5)
    config = load_config("synthetic", overrides=TINY)
    with pytest.raises(DatasetError, match="none of the 2 frames has a valid depth pixel"):
        pipeline.run(datasets.open(scene, config.dataset), config, tmp_path / "run", device="cpu")
    assert not (tmp_path / "run").exists()


def _tiny_without_checkpoints():
    return load_config("synthetic", overrides={**TINY, "run": {**TINY["run"], "checkpoint_every_keyframes": 0}})


def test_an_error_inside_a_frame_writes_no_checkpoint_of_its_half_updated_state(scene, tmp_path, monkeypatch):
    """An error in frame 5's mapping (its pose recorded, the map half-updated) leaves no checkpoint behind
    (there was no periodic one): a state that would load and be silently wrong is never saved."""
    from neds_slam.slam.back_end.mapping import Mapper

    original = Mapper.map

    def failing_map(self, gmap, window, *args, **kwargs):
        if window[0].frame_index == 5:
            raise _Killed
        return original(self, gmap, window, *args, **kwargs)

    monkeypatch.setattr(Mapper, "map", failing_map)
    config = _tiny_without_checkpoints()
    with pytest.raises(_Killed):
        pipeline.run(datasets.open(scene, config.dataset), config, tmp_path / "run", device="cpu")
    assert not (tmp_path / "run" / "checkpoint.pt").exists()


def test_an_error_between_frames_checkpoints_the_frames_done(scene, tmp_path):
    """An error after frame 5 was processed (here the observer's, as a viewer's would be) saves a checkpoint
    at frame 6; --resume finishes the run with one pose per frame."""
    def observer(slam, report, frame):
        if report.position == 5:
            raise _Killed

    config = _tiny_without_checkpoints()
    out = tmp_path / "run"
    with pytest.raises(_Killed):
        pipeline.run(datasets.open(scene, config.dataset), config, out, device="cpu", observer=observer)
    state = checkpoint.load_checkpoint(out / "checkpoint.pt")
    assert state["next_position"] == 6 and state["slam"]["positions"] == list(range(6))
    metrics = pipeline.run(datasets.open(scene, config.dataset), config, out, device="cpu", resume=True)
    assert metrics["frames"] == FRAMES and metrics["ate_frames"] == FRAMES
    _assert_complete(out)


def test_ctrl_c_inside_a_frame_stops_after_it_with_a_checkpoint(scene, tmp_path, monkeypatch):
    """SIGINT in the middle of frame 5's mapping does not interrupt it: the frame completes, a checkpoint at
    frame 6 is written, and then the run stops with KeyboardInterrupt."""
    import signal

    from neds_slam.slam.back_end.mapping import Mapper

    original = Mapper.map
    mapped = []

    def interrupted_map(self, gmap, window, *args, **kwargs):
        if window[0].frame_index == 5:
            signal.raise_signal(signal.SIGINT)
        stats = original(self, gmap, window, *args, **kwargs)
        mapped.append(window[0].frame_index)
        return stats

    monkeypatch.setattr(Mapper, "map", interrupted_map)
    config = _tiny_without_checkpoints()
    out = tmp_path / "run"
    # As in a terminal: a background job (CI under nohup) starts with SIGINT ignored.
    outer = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            pipeline.run(datasets.open(scene, config.dataset), config, out, device="cpu")
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the handler is restored
    finally:
        signal.signal(signal.SIGINT, outer)
    assert mapped[-1] == 5  # frame 5 was mapped to the end
    state = checkpoint.load_checkpoint(out / "checkpoint.pt")
    assert state["next_position"] == 6


def test_a_run_that_failed_in_its_report_resumes_into_it_with_a_corrected_config(tmp_path, monkeypatch):
    """A report that fails after the loop (its plot here, as a full disk would) keeps a checkpoint of the
    finished loop; a resume with a corrected report key (run.grid_frames) writes the report without
    processing a frame again."""
    import errno

    from neds_slam.run import report

    scene = write_synthetic_scene(tmp_path / "scene", frames=3, width=48, height=32, seed=2)
    tiny = {"dataset": {"downscale": 1.0}, "tracking": {"iterations": 3}, "mapping": {"iterations": 3},
            "run": {"progress": False, "warmup": False, "checkpoint_every_keyframes": 0}}
    config = load_config("ci", overrides=tiny)
    dataset = datasets.open(scene, config.dataset)

    def full_disk(path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    with monkeypatch.context() as patch:
        patch.setattr(report.plots, "plot_trajectory", full_disk)
        with pytest.raises(OSError, match="No space left"):
            pipeline.run(dataset, config, tmp_path / "run", device="cpu")
    assert (tmp_path / "run" / "checkpoint.pt").is_file()
    _, before = read_tum(tmp_path / "run" / "trajectory_est.txt")

    def no_frame(*args, **kwargs):
        raise AssertionError("a frame was processed again")

    monkeypatch.setattr(pipeline.Slam, "process", no_frame)
    corrected = load_config("ci", overrides={**tiny, "run": {**tiny["run"], "grid_frames": 2}})
    metrics = pipeline.run(dataset, corrected, tmp_path / "run", device="cpu", resume=True)
    assert metrics["frames"] == 3 and metrics["num_gaussians"] > 0
    assert (tmp_path / "run" / "metrics.json").is_file() and (tmp_path / "run" / "trajectory.png").is_file()
    assert not (tmp_path / "run" / "checkpoint.pt").exists()
    _, after = read_tum(tmp_path / "run" / "trajectory_est.txt")
    np.testing.assert_array_equal(after, before)
    assert "grid_frames: 2" in (tmp_path / "run" / "config.yaml").read_text()
