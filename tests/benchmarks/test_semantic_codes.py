"""benchmarks/semantic_codes.py on a finished semantic run: class by class, what the map holds."""

import json

import semantic_codes  # benchmarks/semantic_codes.py (conftest puts benchmarks/ on sys.path)
import torch
from neds_slam.slam.map.gaussian_map import GaussianMap
from tests.benchmarks.rooms import semantic_run
from toolkit.results import read_record


def test_class_rows_agree_with_the_run_metrics_and_its_map(tmp_path, capsys):
    """Each class row's map IoU is metrics.json's; no more Gaussians decode to the classes than the map holds."""
    (run_dir,) = semantic_run().glob("gt_*_32x24")
    assert semantic_codes.main([str(run_dir), "--record", str(tmp_path)]) == 0
    assert "| class | Gaussians decoded to it | map IoU | 2D IoU |" in capsys.readouterr().out
    (path,) = tmp_path.glob("*_cpu_semantic_codes.json")
    rows = read_record(path)["rows"]
    per_class = json.loads((run_dir / "metrics.json").read_text())["miou_per_class"]
    assert rows and all(row["map_iou"] == per_class.get(row["class"]) for row in rows)
    held = GaussianMap.load(run_dir / "map.pt", device=torch.device("cpu")).means.shape[0]
    assert sum(row["gaussians"] for row in rows) <= held
    assert all(0.0 <= row["saturated_fraction"] <= 1.0 for row in rows)
