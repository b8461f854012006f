"""Running a sweep: check the spec, make its synthetic datasets, dispatch the runs, keep the ledger, write
the summary. A finished run is never redone; an interrupted one continues from its checkpoint."""

from __future__ import annotations

import concurrent.futures
import math
from dataclasses import dataclass
from pathlib import Path

from neds_slam.sweeps.ledger import DONE, FAILED, QUEUED, RUNNING, Ledger, RunRecord
from neds_slam.sweeps.plan import SweepRun, plan_runs
from neds_slam.sweeps.progress import SweepProgress
from neds_slam.sweeps.spec import SweepSpec, read_spec
from neds_slam.sweeps.summary import RunRow, write_summary
from neds_slam.sweeps.worker import read_progress, side_files

POLL_S = 1.0
"""How often the sweep looks at its running runs' progress files."""


@dataclass(frozen=True)
class SweepResult:
    """What a sweep ended with: one row per run (in the spec's order) and the summary files."""

    rows: list[RunRow]
    summary_files: list[Path]

    @property
    def failed(self) -> list[RunRow]:
        return [row for row in self.rows if row.status == FAILED]

    @property
    def complete(self) -> bool:
        return all(row.status == DONE for row in self.rows)


def make_synthetic_datasets(spec: SweepSpec, runs: list[SweepRun]) -> None:
    """Writes each synthetic dataset the runs use, once (kept across restarts: a folder with all its frames
    is reused; a half-written one is written again)."""
    from neds_slam.datasets.sensor_noise import KinectNoise
    from neds_slam.datasets.synthetic import write_synthetic_scene

    made: set[Path] = set()
    for run in runs:
        entry = run.dataset
        if entry.synthetic is None or entry.path in made:
            continue
        made.add(entry.path)
        marker = entry.path / ".complete"
        if marker.is_file():
            continue
        args = dict(entry.synthetic)
        kinect = args.pop("kinect", False)
        print(f"sweep: writing the synthetic dataset {entry.name!r} to {entry.path}")
        write_synthetic_scene(entry.path, kinect=KinectNoise() if kinect else None, **args)
        marker.write_text("written by neds-slam sweep\n")


def _scalar_metrics(metrics: dict | None) -> dict | None:
    """The numbers and strings of a metrics dict (the ledger keeps these; lists and per-class tables stay
    in the run folder's metrics.json)."""
    if metrics is None:
        return None
    return {k: v for k, v in metrics.items() if v is None or isinstance(v, (bool, int, float, str))
            and not (isinstance(v, float) and not math.isfinite(v))}


def _rows(runs: list[SweepRun], ledger: Ledger, out: Path) -> list[RunRow]:
    rows = []
    for run in runs:
        record = ledger.get(run.name)
        rows.append(RunRow(run.config_name, run.dataset.name, record.status, record.error,
                           record.metrics if record.status == DONE else None, str(run.folder.relative_to(out))))
    return rows


def run_sweep(spec_path: Path, out: Path, backend_factory, *, retry_failed: bool = False,
              progress: bool = True) -> SweepResult:
    """Runs every run of the spec that is not done yet, `backend_factory()` giving the backend (made only
    once the spec has been checked, so a bad spec starts no worker and no Ray connection).

    A run the ledger records as done (and whose folder still has its metrics) is skipped; one recorded as
    failed is skipped unless `retry_failed`; every other one runs with --resume semantics, so an
    interrupted run continues from its checkpoint. One failed run never stops the others. Ctrl-C stops
    the sweep: running runs checkpoint at the end of their frame, and starting the sweep again continues.

    Raises:
        SpecError: the spec cannot run (naming the spec line), before anything runs.
    """
    spec = read_spec(spec_path)
    out = Path(out).resolve()
    runs = plan_runs(spec, out)
    out.mkdir(parents=True, exist_ok=True)
    make_synthetic_datasets(spec, runs)
    ledger = Ledger(out)
    bar = SweepProgress(len(runs), enabled=progress)
    todo: list[SweepRun] = []
    for run in runs:
        record = ledger.get(run.name)
        if record.status == DONE and (run.folder / "metrics.json").is_file():
            bar.finished_run(run.name, DONE, "(finished earlier)")
        elif record.status == FAILED and not retry_failed:
            bar.finished_run(run.name, FAILED, f"(failed earlier; --retry-failed runs it again): {record.error}")
        else:
            todo.append(run)
    title = spec.description or f"Sweep {spec.source.stem}"
    if not todo:
        bar.close()
        rows = _rows(runs, ledger, out)
        return SweepResult(rows, write_summary(out, rows, title))
    backend = backend_factory()
    print(f"sweep: {len(todo)} of {len(runs)} runs to do on {backend.describe()}")
    for run in todo:
        ledger.records[run.name] = RunRecord(status=QUEUED)
        bar.queued(run.name)
    ledger.save()
    cancelled = True
    try:
        _dispatch(todo, backend, ledger, bar, out)
        cancelled = False
    finally:
        backend.shutdown(cancel=cancelled)
        bar.close()
        rows = _rows(runs, ledger, out)
        files = write_summary(out, rows, title)
    return SweepResult(rows, files)


def _dispatch(todo: list[SweepRun], backend, ledger: Ledger, bar: SweepProgress, out: Path) -> None:
    waiting = list(todo)
    running: dict[concurrent.futures.Future, SweepRun] = {}
    while waiting or running:
        while waiting and len(running) < backend.slots:
            run = waiting.pop(0)
            running[backend.submit(run, str(out))] = run
            ledger.set(run.name, RUNNING)
            bar.running(run.name, None, force=True)
        finished, _ = concurrent.futures.wait(list(running), timeout=POLL_S,
                                              return_when=concurrent.futures.FIRST_COMPLETED)
        for future in finished:
            run = running.pop(future)
            result = _result_of(future, run)
            metrics = _scalar_metrics(result.get("metrics"))
            ledger.set(run.name, result["status"], error=result.get("error"), seconds=result.get("seconds"),
                       metrics=metrics)
            detail = _done_detail(metrics, result.get("seconds")) if result["status"] == DONE else result.get("error")
            bar.finished_run(run.name, result["status"], detail or "")
        for run in running.values():
            bar.running(run.name, read_progress(side_files(out, run)[1]))


def _done_detail(metrics: dict | None, seconds: float | None) -> str:
    """'ATE 0.312 cm, PSNR 31.20 dB, 42 s' (what a finished run's line says; n/a for a missing metric)."""
    def number(key: str, fmt: str) -> str:
        value = (metrics or {}).get(key)
        return "n/a" if not isinstance(value, (int, float)) else format(value, fmt)

    took = f", {seconds:.0f} s" if seconds is not None else ""
    return f"ATE {number('ate_rmse_cm', '.3f')} cm, PSNR {number('psnr', '.2f')} dB{took}"


def _result_of(future: concurrent.futures.Future, run: SweepRun) -> dict:
    """The worker's result, or a failure naming what killed the worker (a crashed process, a lost Ray node)."""
    try:
        return future.result()
    except Exception as error:  # the worker itself died: the run failed, the sweep goes on
        return dict(name=run.name, status=FAILED, metrics=None, seconds=None,
                    error=f"worker lost: {type(error).__name__}: {error}")
