"""benchmarks/compile_cuda.py: NVRTC compiles the first kernels for sm_90 without a GPU, and counts their PTX."""

import compile_cuda  # benchmarks/compile_cuda.py (conftest puts benchmarks/ on sys.path)
from toolkit.results import read_record


def test_the_first_four_modules_compile_and_the_gradient_kernel_has_atomics(tmp_path):
    """projection, binning and the simple compositing forward and backward each leave PTX; the backward has
    more global atomics than the forward (its gradients are summed per Gaussian across pixels)."""
    assert compile_cuda.main(["--only", "4", "--out", str(tmp_path / "ptx"), "--record", str(tmp_path)]) == 0
    assert len(list((tmp_path / "ptx").glob("*/*.ptx"))) == 4
    (path,) = tmp_path.glob("*_cpu_compile_cuda.json")
    rows = read_record(path)["rows"]
    assert [row["module"] for row in rows][:2] == ["wsplat.kernels.projection", "wsplat.kernels.binning"]
    assert all(row["arch"] == 90 for row in rows)
    assert rows[3]["global_atomics"] > rows[2]["global_atomics"]
