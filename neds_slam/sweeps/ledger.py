"""DIR/sweep_state.json: what each run of a sweep did last (done, failed with its error, running).

The ledger is the sweep's memory across restarts: a finished run is not run again, a failed one is
reported and skipped until --retry-failed, and a run the ledger says was running when the sweep stopped
continues from its run folder's checkpoint. It is rewritten atomically after every change, so a killed
sweep leaves a readable ledger.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from neds_slam.common import files
from neds_slam.common.errors import UserError
from neds_slam.common.text_files import read_text
from neds_slam.common.text_files import parse_json

STATE_FILE = "sweep_state.json"
QUEUED, RUNNING, DONE, FAILED = "queued", "running", "done", "failed"


@dataclass
class RunRecord:
    """The last known state of one run: its status, the error of a failed run, seconds it took, and its
    metrics once done."""

    status: str = QUEUED
    error: str | None = None
    seconds: float | None = None
    metrics: dict | None = None
    updated: float = field(default_factory=time.time)


class Ledger:
    """The records of a sweep's runs by run name, saved to <out>/sweep_state.json on every change."""

    def __init__(self, out: Path):
        self.path = Path(out) / STATE_FILE
        self.records: dict[str, RunRecord] = {}
        if self.path.is_file():
            try:
                saved = parse_json(read_text(self.path))
                self.records = {name: RunRecord(**record) for name, record in saved.get("runs", {}).items()}
            except (ValueError, TypeError, AttributeError) as error:  # edited by hand, or another program's
                raise UserError(f"{self.path}: not a sweep's state file ({getattr(error, 'problem', error)}); "
                                "move it away to start the sweep's bookkeeping afresh (finished runs are "
                                "found again from their folders)") from None

    def get(self, name: str) -> RunRecord:
        return self.records.get(name) or RunRecord()

    def set(self, name: str, status: str, **info) -> RunRecord:
        record = RunRecord(status=status, **info)
        self.records[name] = record
        self.save()
        return record

    def save(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        files.write_text(self.path, json.dumps({"runs": {n: asdict(r) for n, r in self.records.items()}},
                                                    indent=2, default=str))
