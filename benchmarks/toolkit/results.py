"""The one schema of a measurement's raw record, and its writer, reader and validator.

Every measurement the docs cite is one JSON file at the top level of ``benchmarks/results/``, named
``<YYYY-MM-DD>_<machine>_<benchmark>[_<label>].json`` (machine a slug: ``cpu``, ``h100``, ``h200``):

```json
{
  "schema": "wsplat-bench/1",
  "benchmark": "render",
  "date": "2026-12-16",
  "machine": {"device": "NVIDIA H100 80GB HBM3", "kind": "gpu"},
  "tree": "38f261a",
  "command": "python benchmarks/render.py --sizes 1000000,3000000 --repeats 30",
  "rows": [{"case": "1M fwd+bwd", "median_ms": 2.51}],
  "notes": "optional free text",
  "artefacts": ["2026-12-16_h100_render/"]
}
```

``machine`` holds ``device`` and ``kind`` (``"gpu"`` or ``"cpu"``), optionally ``host`` (the CPU model) and
``notes``. ``tree`` is the measured commit (7-40 hex digits, ``+dirty`` when the tree had uncommitted
changes). ``rows`` is a non-empty list of flat objects whose values are numbers, strings, booleans or
null, units in the key's suffix (``_ms``, ``_cm``, ``_db``, ``_fps``, ``_mb``, ``_s``). ``artefacts`` are
paths relative to ``benchmarks/results/`` of raw outputs kept beside the record.

A benchmark script writes its record with::

    from toolkit.results import record, write_record
    write_record(out_dir, record("render", rows, command=" ".join(sys.argv)))
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import platform
import re
import subprocess
import tempfile
from pathlib import Path, PurePosixPath
from typing import Any

SCHEMA = "wsplat-bench/1"

RESULTS_DIR = Path(__file__).resolve().parents[1] / "results"
"""Where the records of this repository live: ``benchmarks/results/``."""

_KEYS_REQUIRED = ("schema", "benchmark", "date", "machine", "tree", "command", "rows")
_KEYS_OPTIONAL = ("notes", "artefacts")
_MACHINE_REQUIRED = ("device", "kind")
_MACHINE_OPTIONAL = ("host", "notes")
_MACHINE_KINDS = ("gpu", "cpu")
_BENCHMARK = re.compile(r"[a-z0-9][a-z0-9_]*")
_TREE = re.compile(r"[0-9a-f]{7,40}(\+dirty)?")
_DATE = re.compile(r"\d{4}-\d{2}-\d{2}")
_FILE_NAME = re.compile(r"(?P<date>\d{4}-\d{2}-\d{2})_(?P<machine>[a-z0-9]+)_(?P<rest>[a-z0-9_-]+)\.json")
_LABEL = re.compile(r"[a-z0-9_-]+")
# The card families whose slug is their name in the device string; any other GPU's slug is "gpu".
_GPU_SLUGS = ("h100", "h200", "a100", "l40s", "l4", "a10g", "t4", "v100", "rtx4090", "rtx3090")


def _repository_root() -> Path:
    return Path(__file__).resolve().parents[2]


def current_machine() -> dict[str, str]:
    """The machine this process runs on: the CUDA card torch sees, else the CPU.

    Returns:
        ``{"device": ..., "kind": "gpu" | "cpu", "host": ...}``: the card's name (or ``"<N>-core CPU"``)
        and the host CPU's model as ``platform.processor()`` reports it (omitted where it reports nothing).
    """
    machine: dict[str, str]
    try:
        import torch

        has_cuda = torch.cuda.is_available()
    except ImportError:  # the results writer does not need torch; without it there is no card to name
        has_cuda = False
    if has_cuda:
        machine = {"device": torch.cuda.get_device_name(torch.cuda.current_device()), "kind": "gpu"}
    else:
        machine = {"device": f"{os.cpu_count()}-core CPU", "kind": "cpu"}
    host = platform.processor()
    if host:
        machine["host"] = host
    return machine


def current_tree(repository: Path | None = None) -> str:
    """The commit of the code being measured: ``git rev-parse --short HEAD``, plus ``+dirty`` where
    ``git status --porcelain`` shows changes to tracked files (untracked files are not the code measured).

    Raises:
        RuntimeError: not inside a git checkout (pass ``tree=`` to :func:`record` then).
    """
    cwd = repository if repository is not None else _repository_root()
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=cwd, check=True, capture_output=True,
                              text=True).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=cwd, check=True,
                                capture_output=True, text=True).stdout
    except (OSError, subprocess.CalledProcessError) as error:
        raise RuntimeError(f"cannot tell the measured tree from git in {cwd} ({error}); pass tree=") from error
    return head + ("+dirty" if status.strip() else "")


def machine_slug(machine: dict[str, Any]) -> str:
    """The file-name slug of a record's machine: ``cpu`` for a CPU, the card family (``h100``, ``h200``, ...)
    for a GPU whose device names one, else ``gpu``."""
    if machine.get("kind") == "cpu":
        return "cpu"
    device = str(machine.get("device", "")).lower().replace(" ", "")
    for slug in _GPU_SLUGS:
        if slug in device:
            return slug
    return "gpu"


def record(benchmark: str, rows: list[dict[str, Any]], *, command: str, machine: dict[str, Any] | None = None,
           tree: str | None = None, date: str | None = None, notes: str | None = None,
           artefacts: list[str] | None = None) -> dict[str, Any]:
    """One measurement's record in the schema, the fields not given filled from the running process.

    Args:
        benchmark: which benchmark (the script's stem under ``benchmarks/``, or ``slam_run``, ...).
        rows: the numbers, one flat dict per case; units in key suffixes (``median_ms``, ``ate_cm``).
        command: the command line that produced the numbers.
        machine: defaults to :func:`current_machine`.
        tree: defaults to :func:`current_tree`.
        date: ISO date; defaults to today's (UTC).
        notes: optional free text.
        artefacts: optional paths, relative to ``benchmarks/results/``, of raw outputs kept beside it.

    Raises:
        ValueError: the record breaks the schema; the message names every offending key.
    """
    out: dict[str, Any] = {
        "schema": SCHEMA,
        "benchmark": benchmark,
        "date": date if date is not None else _dt.datetime.now(_dt.timezone.utc).date().isoformat(),
        "machine": dict(machine) if machine is not None else current_machine(),
        "tree": tree if tree is not None else current_tree(),
        "command": command,
        "rows": [dict(row) for row in rows],
    }
    if notes is not None:
        out["notes"] = notes
    if artefacts is not None:
        out["artefacts"] = list(artefacts)
    problems = validate_record(out)
    if problems:
        raise ValueError("record breaks " + SCHEMA + ": " + "; ".join(problems))
    return out


def _is_flat_value(value: Any) -> bool:
    if value is None or isinstance(value, (bool, str)):
        return True
    if isinstance(value, (int, float)):
        return math.isfinite(value)
    return False


def validate_record(obj: Any) -> list[str]:
    """Every way ``obj`` breaks the schema, each message naming the key; empty when it is a good record."""
    if not isinstance(obj, dict):
        return [f"record: expected a JSON object, got {type(obj).__name__}"]
    problems = [f"{key}: missing" for key in _KEYS_REQUIRED if key not in obj]
    problems += [f"{key}: unknown key" for key in obj if key not in _KEYS_REQUIRED + _KEYS_OPTIONAL]

    if "schema" in obj and obj["schema"] != SCHEMA:
        problems.append(f"schema: expected {SCHEMA!r}, got {obj['schema']!r}")
    if "benchmark" in obj and not (isinstance(obj["benchmark"], str) and _BENCHMARK.fullmatch(obj["benchmark"])):
        problems.append(f"benchmark: expected a name of [a-z0-9_], got {obj['benchmark']!r}")
    if "date" in obj:
        date = obj["date"]
        valid = isinstance(date, str) and _DATE.fullmatch(date)
        if valid:
            try:
                _dt.date.fromisoformat(date)
            except ValueError:
                valid = False
        if not valid:
            problems.append(f"date: expected an ISO date YYYY-MM-DD, got {date!r}")
    if "machine" in obj:
        problems += _machine_problems(obj["machine"])
    if "tree" in obj and not (isinstance(obj["tree"], str) and _TREE.fullmatch(obj["tree"])):
        problems.append(f"tree: expected 7-40 lower-case hex digits (optionally +dirty), got {obj['tree']!r}")
    if "command" in obj and not (isinstance(obj["command"], str) and obj["command"].strip()):
        problems.append(f"command: expected a non-empty string, got {obj['command']!r}")
    if "rows" in obj:
        problems += _rows_problems(obj["rows"])
    if "notes" in obj and not isinstance(obj["notes"], str):
        problems.append(f"notes: expected a string, got {type(obj['notes']).__name__}")
    if "artefacts" in obj:
        problems += _artefacts_problems(obj["artefacts"])
    return problems


def _machine_problems(machine: Any) -> list[str]:
    if not isinstance(machine, dict):
        return [f"machine: expected an object, got {type(machine).__name__}"]
    problems = [f"machine.{key}: missing" for key in _MACHINE_REQUIRED if key not in machine]
    problems += [f"machine.{key}: unknown key" for key in machine if key not in _MACHINE_REQUIRED + _MACHINE_OPTIONAL]
    if "kind" in machine and machine["kind"] not in _MACHINE_KINDS:
        problems.append(f"machine.kind: expected one of {_MACHINE_KINDS}, got {machine['kind']!r}")
    for key in ("device", "host", "notes"):
        if key in machine and not (isinstance(machine[key], str) and machine[key].strip()):
            problems.append(f"machine.{key}: expected a non-empty string, got {machine[key]!r}")
    return problems


def _rows_problems(rows: Any) -> list[str]:
    if not isinstance(rows, list) or not rows:
        return [f"rows: expected a non-empty list of objects, got {rows!r:.60}"]
    problems = []
    for i, row in enumerate(rows):
        if not isinstance(row, dict) or not row:
            problems.append(f"rows[{i}]: expected a non-empty object, got {row!r:.60}")
            continue
        for key, value in row.items():
            if not _is_flat_value(value):
                problems.append(f"rows[{i}].{key}: expected a finite number, string, boolean or null, got {value!r:.60}")
    return problems


def _artefacts_problems(artefacts: Any) -> list[str]:
    if not isinstance(artefacts, list):
        return [f"artefacts: expected a list of paths, got {type(artefacts).__name__}"]
    problems = []
    for i, path in enumerate(artefacts):
        if not (isinstance(path, str) and path.strip()):
            problems.append(f"artefacts[{i}]: expected a non-empty path, got {path!r}")
            continue
        pure = PurePosixPath(path)
        if pure.is_absolute() or ".." in pure.parts:
            problems.append(f"artefacts[{i}]: expected a path inside benchmarks/results/, got {path!r}")
    return problems


def file_name_problems(path: str | Path, obj: dict[str, Any]) -> list[str]:
    """Where a record's file name disagrees with ``<date>_<machine>_<benchmark>[_<label>].json`` and its content."""
    name = Path(path).name
    match = _FILE_NAME.fullmatch(name)
    if match is None:
        return [f"{name}: expected <YYYY-MM-DD>_<machine>_<benchmark>[_<label>].json"]
    problems = []
    if match["date"] != obj.get("date"):
        problems.append(f"{name}: the name's date {match['date']} is not the record's date {obj.get('date')!r}")
    machine = obj.get("machine")
    if isinstance(machine, dict) and match["machine"] != machine_slug(machine):
        problems.append(f"{name}: the name's machine {match['machine']!r} is not the record's {machine_slug(machine)!r}")
    benchmark = obj.get("benchmark")
    rest = match["rest"]
    if isinstance(benchmark, str) and not (rest == benchmark or rest.startswith(benchmark + "_")):
        problems.append(f"{name}: the name does not carry the record's benchmark {benchmark!r} after the machine")
    return problems


def file_name(obj: dict[str, Any], label: str | None = None) -> str:
    """The file name a record is written under: ``<date>_<machine>_<benchmark>[_<label>].json``."""
    if label is not None and not _LABEL.fullmatch(label):
        raise ValueError(f"label: expected [a-z0-9_-]+, got {label!r}")
    suffix = f"_{label}" if label else ""
    return f"{obj['date']}_{machine_slug(obj['machine'])}_{obj['benchmark']}{suffix}.json"


def write_record(path_or_dir: str | Path, obj: dict[str, Any], *, label: str | None = None,
                 overwrite: bool = False) -> Path:
    """Writes a record atomically (a reader never sees half a file) and returns its path.

    Args:
        path_or_dir: the file to write, or a directory to write it into under :func:`file_name`.
        obj: the record, as :func:`record` builds it.
        label: the optional file-name label when ``path_or_dir`` is a directory.
        overwrite: replace an existing file; without it an existing record is never replaced.

    Raises:
        ValueError: the record breaks the schema, or the given file name disagrees with it.
        FileExistsError: the file exists and ``overwrite`` is False.
    """
    problems = validate_record(obj)
    target = Path(path_or_dir)
    if target.is_dir():
        target = target / file_name(obj, label)
    elif not problems:
        problems += file_name_problems(target, obj)
    if problems:
        raise ValueError(f"{target}: record breaks {SCHEMA}: " + "; ".join(problems))
    text = json.dumps(obj, indent=2, ensure_ascii=False) + "\n"
    if not overwrite and target.exists():
        raise FileExistsError(f"{target} exists; pass overwrite=True to replace it")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        if overwrite:
            os.replace(tmp, target)
        else:
            # A hard link fails if the name appeared since the check above, so a record written meanwhile
            # by another process is not replaced either.
            os.link(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)
    return target


def read_record(path: str | Path) -> dict[str, Any]:
    """A record read from ``path`` and validated.

    Raises:
        ValueError: the file is not JSON or breaks the schema; the message names the file and every problem.
    """
    path = Path(path)
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as error:
        raise ValueError(f"{path}: not a readable JSON record ({error})") from error
    problems = validate_record(obj)
    if problems:
        raise ValueError(f"{path}: breaks {SCHEMA}: " + "; ".join(problems))
    return obj
