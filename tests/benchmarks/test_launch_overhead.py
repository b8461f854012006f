"""benchmarks/launch_overhead.py on a tiny CPU case: every way of launching is timed for every case, the packed
path is the reference of its own rows, and a render is timed on both launch paths."""

import json
import math

import launch_overhead  # benchmarks/launch_overhead.py (tests/benchmarks/conftest.py puts benchmarks/ on sys.path)

TINY = ["--device", "cpu", "--repeats", "1", "--iterations", "20", "--render-iterations", "2"]


def test_every_case_is_timed_on_each_way_with_packed_as_the_reference(tmp_path):
    """Each case has a packed row at ratio 1 and a public row; every time is positive and finite; the
    renders were timed forward and forward + backward on both paths."""
    assert launch_overhead.main(TINY + ["--json", str(tmp_path / "rows.json")]) == 0
    rows = json.loads((tmp_path / "rows.json").read_text())
    cases = {row["case"] for row in rows}
    for case in cases:
        ways = {row["way"]: row for row in rows if row["case"] == case}
        assert {"packed", "public"} <= set(ways), case
        assert ways["packed"]["vs_packed"] == 1.0
    assert all(math.isfinite(row["host_us"]) and row["host_us"] > 0 for row in rows)
    renders = [case for case in cases if case.startswith("render")]
    assert any("forward+backward" in case for case in renders) and len(renders) == 2
