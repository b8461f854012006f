"""benchmarks/host_sections.py on the CPU: the wrapped host steps are counted per iteration and recorded."""

import host_sections  # benchmarks/host_sections.py (conftest puts benchmarks/ on sys.path)
from toolkit.results import read_record


def test_every_render_step_is_counted_once_per_iteration(tmp_path):
    """render(), the forward and the backward each run once per fwd+bwd; no section takes longer than the total
    (sections are inclusive and nested inside it)."""
    assert host_sections.main(["cpu", "--iterations", "5", "--record", str(tmp_path)]) == 0
    (path,) = tmp_path.glob("*_cpu_host_sections.json")
    rows = {row["section"]: row for row in read_record(path)["rows"]}
    total = rows.pop("fwd+bwd total (wrappers included)")["per_iteration_us"]
    for name in ("wsplat.render", "Rasterization.forward", "Rasterization.backward", "loss.backward()"):
        assert rows[name]["calls_per_iteration"] == 1.0
    assert all(0 < row["per_iteration_us"] <= total for row in rows.values())
