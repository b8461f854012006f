"""Running a sweep: check the spec, make its synthetic datasets, dispatch the runs, keep the ledger, write
the summary. A finished run is never redone; an interrupted one continues from its checkpoint."""

from __future__ import annotations

import concurrent.futures
import math
from dataclasses import dataclass
from pathlib import Path

from neds_slam.datasets.synthetic_folder import MARKER
from neds_slam.common.errors import OutputError
from neds_slam.common.locks import FolderLock
from neds_slam.common.outputs import same_file
from neds_slam.common.files import describe_entries, folder_entries
from neds_slam.sweeps.changes import check_unchanged
from neds_slam.sweeps.ledger import DONE, FAILED, QUEUED, RUNNING, STATE_FILE, Ledger, RunRecord
from neds_slam.sweeps.plan import SweepRun, plan_runs
from neds_slam.sweeps.progress import SweepProgress
from neds_slam.sweeps.spec import SpecError, SweepSpec, read_spec
from neds_slam.sweeps.summary import RunRow, write_summary
from neds_slam.sweeps.worker import read_progress, side_files

POLL_S = 1.0
"""How often the sweep looks at its running runs' progress files."""
LEGACY_MARKER = ".complete"
"""What a synthetic dataset of a sweep held once written, before it held its arguments (`MARKER`)."""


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
    """Writes each synthetic dataset the runs use, once, whole (kept across restarts; a sweep killed while
    writing one leaves none, and writes it again).

    Raises:
        SpecError: a dataset's folder holds the scene made with other arguments (the spec's entry changed
            under the same name), naming the spec line.
    """
    from neds_slam.datasets.synthetic_folder import make_scene_folder, scene_arguments
    from neds_slam.common.outputs import FolderClaim

    made: set[Path] = set()
    for run in runs:
        entry = run.dataset
        if entry.synthetic is None or entry.path in made:
            continue
        made.add(entry.path)
        if (entry.path / LEGACY_MARKER).is_file():  # written before the scene recorded its arguments
            continue
        arguments = scene_arguments(**entry.synthetic)
        claim = FolderClaim.of(entry.path, MARKER)
        if claim.own and claim.differences(arguments):
            raise SpecError(f"{spec.source}:{entry.line}: dataset {entry.name!r}: {entry.path} holds the scene made "
                            f"with other arguments ({'; '.join(claim.differences(arguments))}); give the changed "
                            "dataset a new name, or remove that folder")
        if not claim.own:
            print(f"sweep: writing the synthetic dataset {entry.name!r} to {entry.path}")
        make_scene_folder(entry.path, arguments)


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


def claim_folder(out: Path, spec_path: Path, overwrite: bool) -> None:
    """Refuse a non-empty output folder that is not a sweep's (one with sweep_state.json), unless
    `overwrite`: the sweep's run folders, datasets and summaries would mix with what is there. The spec
    itself may be in it."""
    entries = [name for name in folder_entries(out) if not same_file(out / name, spec_path)]
    if entries and not (out / STATE_FILE).is_file() and not overwrite:
        raise OutputError(f"{out}: not empty and not a sweep's folder ({describe_entries(entries)}); choose "
                          "another --out, or pass --overwrite to write the sweep into it")


def run_sweep(spec_path: Path, out: Path, backend_factory, *, retry_failed: bool = False,
              progress: bool = True, overwrite: bool = False) -> SweepResult:
    """`_run_sweep` with `out` locked for this sweep while it runs (neds_slam/common/locks.py): a second
    sweep into the same folder is refused in one line naming the first one's pid (LockedError)."""
    with FolderLock(Path(out).resolve(), "sweep"):
        return _run_sweep(spec_path, out, backend_factory, retry_failed=retry_failed, progress=progress,
                          overwrite=overwrite)


def _run_sweep(spec_path: Path, out: Path, backend_factory, *, retry_failed: bool = False,
               progress: bool = True, overwrite: bool = False) -> SweepResult:
    """Runs every run of the spec that is not done yet, `backend_factory()` giving the backend (made only
    once the spec has been checked, so a bad spec starts no worker and no Ray connection).

    A run the ledger records as done (and whose folder still has its metrics) is skipped; one recorded as
    failed is skipped unless `retry_failed`; every other one runs with --resume semantics, so an
    interrupted run continues from its checkpoint. One failed run never stops the others. Ctrl-C stops
    the sweep: running runs checkpoint at the end of their frame, and starting the sweep again continues.

    Raises:
        SpecError: the spec cannot run (naming the spec line), or a configuration or dataset changed under
            the same name since its runs were made (`check_unchanged`), before anything runs.
        OutputError: `out` is a non-empty folder that is not a sweep's, and `overwrite` is off.
    """
    spec = read_spec(spec_path)
    out = Path(out).resolve()
    runs = plan_runs(spec, out)
    claim_folder(out, spec.source, overwrite)
    check_unchanged(spec, runs)
    out.mkdir(parents=True, exist_ok=True)
    ledger = Ledger(out)
    ledger.save()  # at once: it marks the folder as this sweep's, before its datasets are made
    make_synthetic_datasets(spec, runs)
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
