"""benchmarks/side_by_side.py: wsplat's columns on the CPU (gsplat runs on CUDA only), both on CUDA."""

import math

import pytest
import side_by_side  # benchmarks/side_by_side.py (conftest puts benchmarks/ on sys.path)
import torch
from toolkit.results import read_record

TINY = ["--sizes", "200", "--features", "0", "3", "--width", "32", "--height", "24", "--warmup", "1", "--repeats", "2"]


def test_on_the_cpu_wsplat_alone_fills_its_columns(tmp_path, capsys):
    """One row per feature count; wsplat's three modes positive and finite, gsplat's and the ratios null."""
    assert side_by_side.main(["--device", "cpu", *TINY, "--record", str(tmp_path)]) == 0
    assert "wsplat alone: gsplat runs on CUDA only" in capsys.readouterr().out
    (path,) = tmp_path.glob("*_cpu_side_by_side.json")
    rows = read_record(path)["rows"]
    assert [row["features"] for row in rows] == [0, 3]
    for row in rows:
        assert all(math.isfinite(row[f"wsplat_{mode}_median_ms"]) and row[f"wsplat_{mode}_median_ms"] > 0
                   for mode in side_by_side.MODES)
        assert all(row[f"gsplat_{mode}_median_ms"] is None and row[f"ratio_{mode}"] is None for mode in side_by_side.MODES)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="gsplat and CUDA events need a CUDA device")
def test_on_cuda_the_ratios_are_wsplat_over_gsplat(tmp_path):
    """With gsplat installed, each ratio is wsplat's median over gsplat's."""
    pytest.importorskip("gsplat", reason="gsplat is the optional 'bench' extra")
    assert side_by_side.main(["--device", "cuda", *TINY, "--record", str(tmp_path)]) == 0
    (path,) = tmp_path.glob("*_side_by_side.json")
    for row in read_record(path)["rows"]:
        for mode in side_by_side.MODES:
            assert row[f"ratio_{mode}"] == pytest.approx(row[f"wsplat_{mode}_median_ms"] / row[f"gsplat_{mode}_median_ms"])
