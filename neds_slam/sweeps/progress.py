"""The sweep's progress: one line per run as its state changes, and a bar over the whole sweep."""

from __future__ import annotations

import sys
import time

from neds_slam.sweeps.ledger import DONE, FAILED, QUEUED, RUNNING

RUNNING_LINE_EVERY_S = 30.0
"""A running run's 'frame x/y' line is printed again at most this often (a log stays readable)."""


class SweepProgress:
    """Prints '[k/n] <status> <run> ...' lines and keeps a tqdm bar (runs finished of the sweep) below them."""

    def __init__(self, total: int, *, enabled: bool = True, stream=None):
        self.total = total
        self.enabled = enabled
        self.stream = stream or sys.stdout
        self.finished = 0
        self.last_running_line: dict[str, float] = {}
        self.bar = None
        if enabled and sys.stderr.isatty():  # in a log file a bar is noise; the lines say it all
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="run", desc="sweep", file=sys.stderr, dynamic_ncols=True)

    def line(self, status: str, name: str, detail: str = "") -> None:
        text = f"[{self.finished}/{self.total}] {status:<8} {name}" + (f"  {detail}" if detail else "")
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def queued(self, name: str, detail: str = "") -> None:
        self.line(QUEUED, name, detail)

    def running(self, name: str, frame: tuple[int, int] | None, *, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self.last_running_line.get(name, -1e9) < RUNNING_LINE_EVERY_S:
            return
        self.last_running_line[name] = now
        self.line(RUNNING, name, f"frame {frame[0]}/{frame[1]}" if frame else "")

    def finished_run(self, name: str, status: str, detail: str = "") -> None:
        self.finished += 1
        self.line(DONE if status == DONE else FAILED, name, detail)
        if self.bar is not None:
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
