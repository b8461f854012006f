"""benchmarks/render.py on a tiny CPU case: its table, its --json rows and its results record."""

import json
import math

import render  # benchmarks/render.py (tests/benchmarks/conftest.py puts benchmarks/ on sys.path)
from toolkit.results import read_record

TINY = ["--device", "cpu", "--sizes", "300", "--width", "32", "--height", "24", "--warmup", "1", "--repeats", "2"]


def test_render_times_both_channel_sets_and_records_them(tmp_path, capsys):
    """Two rows (colour, +3 features), each with positive finite forward and fwd+bwd medians no greater than
    their max, in the printed table, the --json file and a record that validates."""
    assert render.main(TINY + ["--json", str(tmp_path / "rows.json"), "--record", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "color+depth+alpha" in printed and "+3 features" in printed
    (path,) = tmp_path.glob("*_cpu_render.json")
    record = read_record(path)
    assert record["command"].startswith("python benchmarks/render.py --device cpu --sizes 300 ")
    rows = record["rows"]
    assert [row["features"] for row in rows] == [0, 3]
    for row in rows:
        for mode in ("forward", "forward_backward"):
            assert math.isfinite(row[f"{mode}_median_ms"]) and 0 < row[f"{mode}_min_ms"] <= row[f"{mode}_median_ms"]
            assert row[f"{mode}_median_ms"] <= row[f"{mode}_max_ms"]
        assert 0.0 < row["coverage"] <= 1.0
    assert [row["forward_backward"] for row in json.loads((tmp_path / "rows.json").read_text())] == \
        [row["forward_backward_median_ms"] for row in rows]


def test_render_host_overhead_records_its_four_rows(tmp_path):
    """--host measures forward and fwd+bwd per call and the two delays to a first launch, all positive."""
    assert render.main(["--device", "cpu", "--host", "--host-iterations", "3", "--record", str(tmp_path)]) == 0
    (path,) = tmp_path.glob("*_cpu_render.json")
    rows = read_record(path)["rows"]
    assert len(rows) == 4 and all(row["per_call_us"] > 0 for row in rows)
    assert rows[1]["per_call_us"] > rows[0]["per_call_us"]  # a forward + backward costs more than a forward


def test_camera_grad_both_alternates_a_row_with_and_without_the_camera_gradient(tmp_path):
    """--camera-grad both with one named variant: four rows (two channel sets x no/yes), the variant named."""
    assert render.main(TINY + ["--camera-grad", "both", "--variants", "simple", "--record", str(tmp_path)]) == 0
    (path,) = tmp_path.glob("*_cpu_render.json")
    rows = read_record(path)["rows"]
    assert [(row["features"], row["camera_grad"]) for row in rows] == [(0, False), (0, True), (3, False), (3, True)]
    assert {row["variant"] for row in rows} == {"simple"}
