"""Sweeps end to end on tiny synthetic scenes: local workers and a local Ray cluster give the runs one would
get one by one, a restarted sweep redoes nothing that finished, a failed run stops nothing else."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from neds_slam.sweeps import ledger as ledger_module
from neds_slam.sweeps.backends import LocalBackend
from neds_slam.sweeps.plan import plan_runs
from neds_slam.sweeps.runner import run_sweep
from neds_slam.sweeps.spec import read_spec

SPEC = """\
description: tiny sweep
datasets:
  - name: seed0
    synthetic: {frames: 4, width: 32, height: 24, seed: 0}
  - name: seed1
    synthetic: {frames: 4, width: 32, height: 24, seed: 1}
configs:
  - name: short
    config: ci
    grid:
      tracking.iterations: [4, 6]
overrides:
  dataset.downscale: 1.0
  run.warmup: false
"""

#: The metrics that do not depend on timing: equal for the same run wherever it ran.
ACCURACY = ("ate_rmse_cm", "psnr", "ssim", "depth_l1_cm", "miou", "num_gaussians")


def _spec(folder: Path, text: str = SPEC) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "spec.yaml"
    path.write_text(text)
    return path


def _accuracy(metrics: dict) -> dict:
    return {key: metrics.get(key) for key in ACCURACY}


def _no_backend():
    raise AssertionError("a sweep with nothing to do must not start workers")


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """The tiny sweep on two local worker processes: (spec, output folder, result)."""
    root = tmp_path_factory.mktemp("sweep")
    spec = _spec(root)
    out = root / "out"
    result = run_sweep(spec, out, lambda: LocalBackend(2, "cpu"), progress=False)
    return spec, out, result


def test_two_local_workers_give_the_runs_one_by_one(local_sweep, tmp_path):
    """Each run of the sweep has the metrics of the same run made alone with `pipeline.run` (one thread,
    as each of the two workers has on two cores)."""
    import wsplat
    from neds_slam import datasets
    from neds_slam.run import pipeline

    spec_path, out, result = local_sweep
    assert result.complete and len(result.rows) == 4
    assert [(r.config, r.dataset) for r in result.rows] == [
        ("short iterations=4", "seed0"), ("short iterations=4", "seed1"),
        ("short iterations=6", "seed0"), ("short iterations=6", "seed1")]
    threads = torch.get_num_threads()
    previous = wsplat.configure(cpu_threads=1)
    torch.set_num_threads(1)
    try:
        for run, row in zip(plan_runs(read_spec(spec_path), out), result.rows):
            alone = pipeline.run(datasets.open(run.dataset.path, run.config.dataset), run.config,
                                 tmp_path / run.folder.relative_to(out), device="cpu")
            assert _accuracy(row.metrics) == pytest.approx(_accuracy(alone), rel=1e-6), run.name
    finally:
        torch.set_num_threads(threads)
        wsplat.configure(cpu_threads=previous.cpu_threads)
    summary = (out / "summary.csv").read_text().splitlines()
    assert len(summary) == 5 and summary[0].startswith("config,dataset,status,ate_rmse_cm")
    text = (out / "summary.md").read_text()
    assert "| short iterations=4 | 2/2 |" in text and "| short iterations=6 | seed1 | done |" in text
    assert (out / "summary.png").stat().st_size > 1000


def test_a_finished_sweep_started_again_redoes_nothing(local_sweep):
    spec_path, out, result = local_sweep
    stamps = {row.folder: (out / row.folder / "metrics.json").stat().st_mtime_ns for row in result.rows}
    again = run_sweep(spec_path, out, _no_backend, progress=False)
    assert again.complete and [r.metrics for r in again.rows] == [r.metrics for r in result.rows]
    assert {row.folder: (out / row.folder / "metrics.json").stat().st_mtime_ns for row in again.rows} == stamps


def test_a_local_ray_cluster_gives_the_same_runs(local_sweep, tmp_path):
    """Each run a Ray task on a cluster the test starts (two CPUs): the same metrics as the local workers'."""
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'wsplat-neds-slam[ray]')")
    from neds_slam.sweeps.backends import RayBackend

    spec_path, _, local = local_sweep
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        result = run_sweep(spec_path, tmp_path / "out", lambda: RayBackend("auto"), progress=False)
    finally:
        ray.shutdown()
    assert result.complete
    for ours, theirs in zip(result.rows, local.rows):
        assert (ours.config, ours.dataset) == (theirs.config, theirs.dataset)
        assert _accuracy(ours.metrics) == pytest.approx(_accuracy(theirs.metrics), rel=1e-6)


def _ledger(out: Path) -> dict:
    try:
        return json.loads((out / ledger_module.STATE_FILE).read_text())["runs"]
    except (OSError, ValueError, KeyError):
        return {}


def test_a_killed_sweep_finishes_when_started_again_without_redoing_finished_runs(tmp_path):
    """The sweep and its worker are killed (SIGKILL, as a power cut would) after its first run finished;
    started again it runs only the others, and says which it skipped."""
    spec = _spec(tmp_path)
    out = tmp_path / "out"
    command = [sys.executable, "-m", "neds_slam.cli", "sweep", str(spec), "--out", str(out), "--no-progress"]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    first = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                             start_new_session=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and first.poll() is None:
        states = [record["status"] for record in _ledger(out).values()]
        if states.count("done") >= 1 and "running" in states:
            break
        time.sleep(0.2)
    assert first.poll() is None, "the sweep ended before it could be killed:\n" + first.stdout.read()
    os.killpg(first.pid, signal.SIGKILL)
    first.wait(timeout=30)
    killed = _ledger(out)
    finished = [name for name, record in killed.items() if record["status"] == "done"]
    assert finished and any(record["status"] == "running" for record in killed.values())
    folders = {run.name: run.folder for run in plan_runs(read_spec(spec), out.resolve())}
    stamps = {name: (folders[name] / "metrics.json").stat().st_mtime_ns for name in finished}

    second = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    assert second.returncode == 0, second.stdout + second.stderr
    assert all(record["status"] == "done" for record in _ledger(out).values()) and len(_ledger(out)) == 4
    assert {name: (folders[name] / "metrics.json").stat().st_mtime_ns for name in finished} == stamps
    lines = second.stdout.splitlines()
    for name in finished:
        assert any("done" in line and name in line and "finished earlier" in line for line in lines)
    assert any(line.split()[1:2] == ["running"] for line in lines)
    assert f"{4 - len(finished)} of 4 runs to do" in second.stdout


def test_a_failed_run_stops_nothing_and_is_retried_only_when_asked(tmp_path):
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "notes.txt").write_text("not a dataset")
    spec = _spec(tmp_path, SPEC.replace("  - name: seed1\n    synthetic: {frames: 4, width: 32, height: 24, seed: 1}",
                                        f"  - name: broken\n    path: {broken}\n    type: replica")
                 .replace("[4, 6]", "[4]"))
    out = tmp_path / "out"
    result = run_sweep(spec, out, lambda: LocalBackend(1, "cpu"), progress=False)
    statuses = {row.dataset: row.status for row in result.rows}
    assert statuses == {"seed0": "done", "broken": "failed"}
    (failed,) = result.failed
    assert str(broken) in failed.error
    assert "## Failed runs" in (out / "summary.md").read_text()
    again = run_sweep(spec, out, _no_backend, progress=False)  # failed earlier: reported, not run
    assert [r.status for r in again.rows] == ["done", "failed"]
    retried = run_sweep(spec, out, lambda: LocalBackend(1, "cpu"), retry_failed=True, progress=False)
    assert [r.status for r in retried.rows] == ["done", "failed"]
    log = next((out / ".sweep").glob("*broken.log")).read_text()
    assert log.count("=== ") == 2  # run twice: first, then on --retry-failed


def test_a_workers_output_goes_to_its_log_native_writes_included(tmp_path, capfd):
    """What a run prints, Python's and native libraries' (Warp writes from C), lands in the run's log."""
    from neds_slam.sweeps.worker import _output_to

    with open(tmp_path / "run.log", "a", encoding="utf-8") as stream, _output_to(stream):
        print("from python")
        print("to stderr", file=sys.stderr)
        os.write(2, b"from native code\n")
    print("after")
    log = (tmp_path / "run.log").read_text()
    assert "from python" in log and "to stderr" in log and "from native code" in log
    captured = capfd.readouterr()
    assert "after" in captured.out and "from native code" not in captured.err


def test_ray_without_a_cluster_is_one_clear_error(monkeypatch):
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'wsplat-neds-slam[ray]')")
    from neds_slam.common.errors import UserError
    from neds_slam.sweeps.backends import RayBackend

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    assert not ray.is_initialized()
    with pytest.raises(UserError, match="no Ray cluster could be reached.*ray start --head"):
        RayBackend("auto")
