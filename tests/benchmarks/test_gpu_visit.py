"""benchmarks/gpu_visit.sh and its shared header: every stage is known and wired, the paths it runs exist,
an unknown stage is refused in one line, and the header says what ran the visit."""

import os
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "gpu_visit.sh"
TEXT = SCRIPT.read_text()


def _bash(*args: str, env_extra: dict | None = None, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, **(env_extra or {})}
    return subprocess.run(["bash", *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120, **kwargs)


def _listed_stages() -> list[str]:
    result = _bash(str(SCRIPT), "--list")
    assert result.returncode == 0, result.stderr
    return [line.split()[0] for line in result.stdout.splitlines()]


def test_every_listed_stage_has_a_block_and_every_block_is_listed():
    """The names --list prints are exactly the names the script's `has NAME` checks test."""
    used = set(re.findall(r"\bhas ([a-z0-9_]+)", TEXT))
    assert set(_listed_stages()) == used


def test_the_default_stages_are_known():
    """The STAGES default names only listed stages."""
    (default,) = re.findall(r"STAGES=\$\{STAGES:-([a-z0-9_,]+)\}", TEXT)
    assert set(default.split(",")) <= set(_listed_stages())


def test_every_test_and_benchmark_path_the_stages_run_exists():
    """The pytest paths and benchmark scripts named in the stages are in the tree (tests move; a stale path
    would only show on the GPU machine)."""
    paths = set(re.findall(r"\b((?:tests|benchmarks)/[\w/.-]+)", TEXT))
    assert paths, "no path found"
    missing = sorted(p for p in paths if not (ROOT / p).exists())
    assert missing == []


@pytest.mark.parametrize("how", ["env", "args"])
def test_an_unknown_stage_is_refused_in_one_line_before_anything_runs(tmp_path, how):
    """STAGES=full,bogus (or the same as arguments) exits 2 with one line naming the stage, and writes no header."""
    if how == "env":
        result = _bash(str(SCRIPT), env_extra={"STAGES": "full,bogus", "OUT": str(tmp_path)})
    else:
        result = _bash(str(SCRIPT), "full", "bogus", env_extra={"OUT": str(tmp_path)})
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [result.stderr.strip()]
    assert result.stderr.startswith("unknown stage 'bogus' (known: quicktests ")
    assert not (tmp_path / "gpu.txt").exists()


def test_the_header_writes_the_machine_versions_and_tree(tmp_path):
    """Sourcing the header and calling write_header leaves gpu.txt with the device line, torch and warp
    versions and the tree's commit; stage() logs to stages.txt."""
    header = ROOT / "benchmarks" / "toolkit" / "visit_header.sh"
    result = _bash("-c", f'source "{header}"; write_header > /dev/null; stage first > /dev/null',
                   env_extra={"OUT": str(tmp_path)})
    assert result.returncode == 0, result.stderr
    lines = (tmp_path / "gpu.txt").read_text().splitlines()
    assert len(lines) == 3
    assert re.match(r"torch \S+ warp \S+$", lines[1])
    assert re.match(r"tree [0-9a-f]{7,}", lines[2])
    assert (tmp_path / "stages.txt").read_text().split()[1] == "first"


def test_ray_scaling_without_a_sweep_prints_its_usage():
    """ray_scaling.sh needs a sweep spec: without one it fails with its usage line, before any work."""
    result = _bash(str(ROOT / "benchmarks" / "ray_scaling.sh"))
    assert result.returncode != 0
    assert "usage: ray_scaling.sh SPEC [N]" in result.stderr


def test_a_cpu_possible_stage_runs_end_to_end(tmp_path):
    """STAGES=host (render.py --host, which runs on the CPU too): the header, the stage log, the visit log and
    the stage's results record all land under $OUT."""
    from toolkit.results import read_record

    result = _bash(str(SCRIPT), env_extra={"STAGES": "host", "OUT": str(tmp_path)})
    assert result.returncode == 0, result.stdout + result.stderr
    assert [line.split(" ", 1)[1] for line in (tmp_path / "stages.txt").read_text().splitlines()] == ["host", "done"]
    assert "host overhead, forward_backward" in (tmp_path / "host.txt").read_text()
    assert "=== host" in (tmp_path / "visit.log").read_text()
    (path,) = (tmp_path / "records" / "host").glob("*_render.json")
    assert len(read_record(path)["rows"]) == 4
