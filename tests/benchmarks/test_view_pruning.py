"""benchmarks/view_pruning.py on a tiny CPU room: every cost it prints is measured and recorded."""

import view_pruning  # benchmarks/view_pruning.py (conftest puts benchmarks/ on sys.path)
from toolkit.results import read_record


def test_vcvp_costs_are_positive_and_grow_with_the_window(tmp_path, capsys):
    """A row per N with five cameras; all times positive; checking 10 keyframes costs more than checking 1."""
    assert view_pruning.main(["--device", "cpu", "--sizes", "300", "--width", "32", "--height", "24", "--repeats", "1",
                              "--record", str(tmp_path)]) == 0
    assert "| 300 | 32x24 |" in capsys.readouterr().out
    (path,) = tmp_path.glob("*_cpu_view_pruning.json")
    (row,) = read_record(path)["rows"]
    assert row["cameras"] == 5
    times = [row[key] for key in ("visibility_ms", "render_fwd_ms", "render_fwd_bwd_ms", "vcvp_w1_ms", "vcvp_w5_ms",
                                  "vcvp_w10_ms")]
    assert all(t > 0 for t in times)
    assert row["vcvp_w10_ms"] > row["vcvp_w1_ms"]
