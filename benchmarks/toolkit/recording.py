"""The `--record PATH` option every benchmark that prints a table shares: its rows as a results record
(benchmarks/toolkit/results.py's schema) beside the printed table.

The record's tree is `git rev-parse --short HEAD` (+dirty) of this checkout; where the code runs from a copy
that is not the commit measured (a GPU machine given a working tree), `BENCH_TREE=<commit>` names it.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path
from typing import Any

from toolkit.results import record, write_record


def add_record_option(parser: argparse.ArgumentParser) -> None:
    """Adds --record PATH to a benchmark's parser."""
    parser.add_argument("--record", type=Path, default=None, metavar="PATH",
                        help="also write the rows as a results record: a folder (the file is named "
                             "<date>_<machine>_<benchmark>.json there) or a file of that name")


def command_line(script: str, argv: list[str] | None) -> str:
    """The command that reproduces this run: `python benchmarks/<script>.py ARGS`."""
    args = sys.argv[1:] if argv is None else list(argv)
    return " ".join(["python", f"benchmarks/{Path(script).name}"] + [shlex.quote(str(a)) for a in args])


def write_if_asked(path: Path | None, benchmark: str, rows: list[dict[str, Any]], *, script: str,
                   argv: list[str] | None, notes: str | None = None) -> Path | None:
    """Writes the record when --record was given; returns its path (None when it was not asked for)."""
    if path is None:
        return None
    if path.suffix != ".json":
        path.mkdir(parents=True, exist_ok=True)
    tree = os.environ.get("BENCH_TREE") or None  # None: from git
    written = write_record(path, record(benchmark, rows, command=command_line(script, argv), notes=notes, tree=tree))
    print(f"record written: {written}")
    return written
