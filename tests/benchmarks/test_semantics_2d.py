"""benchmarks/semantics_2d.py on a tiny CPU frame: its three own steps timed and recorded."""

import semantics_2d  # benchmarks/semantics_2d.py (conftest puts benchmarks/ on sys.path)
from toolkit.results import read_record


def test_scff_and_decoder_steps_are_timed(tmp_path):
    """Inference, one training step and the mapping term: three rows with 0 < min <= median <= max."""
    assert semantics_2d.main(["--device", "cpu", "--width", "28", "--height", "28", "--repeats", "2",
                              "--skip-pretrained", "--record", str(tmp_path)]) == 0
    (path,) = tmp_path.glob("*_cpu_semantics_2d.json")
    rows = read_record(path)["rows"]
    assert [row["step"].split(" ")[0] for row in rows] == ["SCFF", "SCFF", "decoder"]
    assert all(0 < row["min_ms"] <= row["median_ms"] <= row["max_ms"] and row["repeats"] == 2 for row in rows)
