"""One run of a sweep, as a worker (a local process or a Ray task) executes it."""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
import traceback
from pathlib import Path

from neds_slam.sweeps.ledger import DONE, FAILED
from neds_slam.sweeps.plan import SweepRun
from neds_slam.common.text_files import parse_json

PROGRESS_EVERY_S = 1.0
"""How often a run's progress file is rewritten (the sweep reads it for its 'frame x/y' lines)."""


def side_files(out: Path, run: SweepRun) -> tuple[Path, Path]:
    """(log, progress file) of a run, kept under <out>/.sweep/ and not in the run folder: a run folder
    holds only what a run writes (a folder with other files in it is not taken for a run folder)."""
    stem = run.folder.relative_to(out).as_posix().replace("/", "__")
    return out / ".sweep" / f"{stem}.log", out / ".sweep" / f"{stem}.progress.json"


class ProgressFile:
    """A pipeline observer writing {"frame": done, "frames": total} at most every PROGRESS_EVERY_S."""

    def __init__(self, path: Path, frames: int):
        self.path = path
        self.frames = frames
        self.written_at = 0.0

    def __call__(self, slam, frame_report, frame) -> None:
        now = time.monotonic()
        done = frame_report.position + 1
        if now - self.written_at >= PROGRESS_EVERY_S or done == self.frames:
            self.write(done)
            self.written_at = now

    def write(self, done: int) -> None:
        from neds_slam.common import files

        files.write_text(self.path, json.dumps({"frame": done, "frames": self.frames}))


def read_progress(path: Path) -> tuple[int, int] | None:
    """(frames done, frames) from a progress file, or None while there is none (or it is mid-write)."""
    try:
        data = parse_json(path.read_text(encoding="utf-8"))
        return int(data["frame"]), int(data["frames"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


@contextlib.contextmanager
def _output_to(stream):
    """Everything the process writes to stdout and stderr goes to `stream` meanwhile: Python's writes and
    native libraries' (Warp's own messages are written from C), by pointing file descriptors 1 and 2 at it."""
    for std in (sys.stdout, sys.stderr):
        std.flush()
    saved = [os.dup(1), os.dup(2)]
    try:
        os.dup2(stream.fileno(), 1)
        os.dup2(stream.fileno(), 2)
        with contextlib.redirect_stdout(stream), contextlib.redirect_stderr(stream):
            yield
            stream.flush()
    finally:
        for std in (sys.stdout, sys.stderr):
            std.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)


def run_one(run: SweepRun, out: str, device: str, threads: int) -> dict:
    """Runs (or resumes, or finds complete) one run of the sweep; never raises for a failed run.

    Its output goes to its log under <out>/.sweep/. Returns {"name", "status" (done or failed), "metrics",
    "error", "seconds"}: the error is the one-line message of a user error, or the traceback's last lines."""
    start = time.perf_counter()
    log, progress = side_files(Path(out), run)
    log.parent.mkdir(parents=True, exist_ok=True)
    result = dict(name=run.name, status=FAILED, metrics=None, error=None, seconds=None)
    with open(log, "a", encoding="utf-8") as stream, _output_to(stream):
        print(f"=== {time.strftime('%Y-%m-%d %H:%M:%S')} {run.name} on {device} (pid {os.getpid()})", flush=True)
        # Imported here, so that what torch and Warp print on start goes to the run's log too.
        import torch

        import wsplat
        from neds_slam import datasets
        from neds_slam.run import pipeline
        from neds_slam.common.errors import UserError

        torch.set_num_threads(threads)
        wsplat.configure(cpu_threads=threads)
        try:
            dataset = datasets.open(run.dataset.path, run.config.dataset)
            metrics = pipeline.run(dataset, run.config, run.folder, device=torch.device(device), resume=True,
                                   observer=ProgressFile(progress, len(dataset)))
            result.update(status=DONE, metrics=metrics)
        except UserError as error:
            result["error"] = str(error)
            print(f"error: {error}")
        except Exception as error:  # a bug in one run must not stop the sweep: reported with its traceback
            text = traceback.format_exc()
            print(text)
            result["error"] = f"{type(error).__name__}: {error} (traceback in {log})"
    result["seconds"] = time.perf_counter() - start
    return result
