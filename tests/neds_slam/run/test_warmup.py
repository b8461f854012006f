"""neds_slam.run.warmup: the start-up pass before a run's timed loop leaves no trace in the run's state."""

import torch

from neds_slam.run import pipeline
from neds_slam.configs import load_config
from neds_slam.run.warmup import warm_up


def test_warm_up_runs_and_leaves_the_global_random_state_alone():
    config = load_config("synthetic")
    state = torch.random.get_rng_state()
    seconds = warm_up(config, "cpu")
    assert seconds > 0
    assert torch.equal(torch.random.get_rng_state(), state)


def test_warm_up_exercises_the_feature_and_label_paths():
    """A map with features and labels (the SCFF configuration) warms up through the same code."""
    config = load_config("synthetic", overrides={"map": {"feature_dim": 3, "with_labels": True}})
    assert warm_up(config, "cpu") > 0


def test_warm_up_loads_the_visibility_pass_when_view_pruning_is_on(monkeypatch):
    """With VCVP on, the warm-up's mapping call is a keyframe's, so the check (and its kernel) runs there."""
    import wsplat

    calls = []
    original = wsplat.visibility
    monkeypatch.setattr(wsplat, "visibility", lambda *a, **k: calls.append(1) or original(*a, **k))
    warm_up(load_config("synthetic", overrides={"pruning": {"views": {"method": "vcvp"}}}), "cpu")
    assert calls
    calls.clear()
    warm_up(load_config("synthetic"), "cpu")
    assert not calls


def test_run_skips_the_warm_up_when_the_config_says_so(tmp_path, monkeypatch):
    from neds_slam import datasets
    from neds_slam.datasets.synthetic import write_synthetic_scene

    calls = []
    monkeypatch.setattr(pipeline, "warm_up", lambda config, device: calls.append(device) or 0.5)
    scene = write_synthetic_scene(tmp_path / "scene", frames=2, width=32, height=24, seed=0)
    overrides = {"tracking": {"iterations": 2}, "mapping": {"iterations": 2, "final_iterations": 0},
                 "run": {"progress": False, "warmup": False}}
    config = load_config("synthetic", overrides=overrides)
    metrics = pipeline.run(datasets.open(scene, config.dataset), config, tmp_path / "off", device="cpu")
    assert calls == [] and metrics["warmup_seconds"] == 0.0
    config = load_config("synthetic", overrides={**overrides, "run": {"progress": False, "warmup": True}})
    metrics = pipeline.run(datasets.open(scene, config.dataset), config, tmp_path / "on", device="cpu")
    assert len(calls) == 1 and metrics["warmup_seconds"] == 0.5
