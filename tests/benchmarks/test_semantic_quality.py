"""benchmarks/semantic_quality.py: a quick GT check end to end, and its verdicts against the targets."""

import json

import semantic_quality  # benchmarks/semantic_quality.py (conftest puts benchmarks/ on sys.path)
from tests.benchmarks.rooms import semantic_run
from toolkit.results import read_record


def test_the_gt_check_runs_and_records_what_the_run_measured():
    """One row for the GT check, its mIoU the run folder's metrics.json value, the GT head scored perfect,
    and the verdict the one the targets give for those numbers."""
    out = semantic_run()
    (path,) = (out / "records").glob("*_cpu_semantic_quality.json")
    (row,) = read_record(path)["rows"]
    (run_dir,) = out.glob("gt_*_32x24")
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert row["check"] == "gt" and row["miou"] == metrics["miou"] and 0.0 <= row["miou"] <= 1.0
    assert row["miou_head"] == 1.0
    assert row["verdict"] == semantic_quality.verdict("gt", metrics)


def test_verdicts_follow_the_targets():
    """GT: every class >= 0.5 and mIoU >= 0.9; a noisy head: the map's mIoU at least the head's + 0.10."""
    assert semantic_quality.verdict("gt", {"miou": 0.95, "miou_per_class": {"a": 0.6}}) == "meets the target"
    assert semantic_quality.verdict("gt", {"miou": 0.95, "miou_per_class": {"a": 0.4}}) == "misses the target"
    assert semantic_quality.verdict("noisy", {"miou": 0.71, "miou_head": 0.6, "miou_per_class": {}}) == "meets the target"
    assert semantic_quality.verdict("noisy", {"miou": 0.65, "miou_head": 0.6, "miou_per_class": {}}) == "misses the target"
