"""benchmarks/viewer_overhead.py on a two-frame room with a quick preset (no browser row)."""

import viewer_overhead  # benchmarks/viewer_overhead.py (conftest puts benchmarks/ on sys.path)
from toolkit.results import read_record


def test_each_viewer_state_runs_the_loop_and_the_open_page_gets_updates(tmp_path):
    """Rows for no viewer, a closed page and an open page, each loop timed; the baseline's overhead is 0 by
    construction; only the open page sent updates."""
    config = tmp_path / "quick.yaml"
    config.write_text("base: synthetic\ntracking:\n  iterations: 3\nmapping:\n  iterations: 3\n  final_iterations: 0\n"
                      "run:\n  warmup: false\n")
    assert viewer_overhead.main(["--frames", "2", "--width", "32", "--height", "24", "--no-browser", "--config",
                                 str(config), "--record", str(tmp_path)]) == 0
    (path,) = tmp_path.glob("*_cpu_viewer_overhead.json")
    rows = {row["viewer"]: row for row in read_record(path)["rows"]}
    assert list(rows) == ["none", "closed page", "open page"]
    assert all(row["loop_s"] > 0 for row in rows.values())
    assert rows["none"]["overhead_percent"] == 0.0
    assert rows["closed page"]["updates"] is None and rows["open page"]["updates"] >= 1
