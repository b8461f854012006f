"""benchmarks/slam_iteration.py on a tiny CPU room: both stages timed, tracking converged, recorded."""

import slam_iteration  # benchmarks/slam_iteration.py (conftest puts benchmarks/ on sys.path)
from toolkit.results import read_record


def test_tracking_and_mapping_iterations_are_timed_and_tracking_closes_the_offset(tmp_path, capsys):
    """Two rows (tracking, mapping) with the preset's iteration counts and positive times; tracking ends
    nearer the true pose than the 1 cm it started from."""
    assert slam_iteration.main(["--device", "cpu", "--n", "400", "--width", "32", "--height", "24",
                                "--config", "synthetic", "--record", str(tmp_path)]) == 0
    assert "tracking converged to" in capsys.readouterr().out
    (path,) = tmp_path.glob("*_cpu_slam_iteration.json")
    rows = read_record(path)["rows"]
    assert [row["stage"] for row in rows] == ["tracking", "mapping"]
    assert all(row["iterations"] == 20 and row["per_iteration_ms"] > 0 for row in rows)  # synthetic.yaml: 20 and 20
    assert rows[0]["tracking_error_cm"] < 1.0
