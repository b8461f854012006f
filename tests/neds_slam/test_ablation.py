"""`neds-slam ablate`: the SCFF table's rows as separate runs (in worker processes), and their table."""

import json

import pytest

from neds_slam.ablation import SCFF_ROWS, row_config, run_table
from neds_slam.configs import SemanticRepresentation


def test_scff_rows_are_the_papers_table_6():
    """Base_S uses label colours; the SCFF rows differ only in the spatial feature and the encoder."""
    configs = [row_config("synthetic", row).semantics for row in SCFF_ROWS]
    assert configs[0].representation is SemanticRepresentation.LABEL_COLORS
    assert [(c.spatial.value, c.encoder, c.gaussian_dim) for c in configs[1:]] == [
        ("none", False, 32), ("sensor", False, 32), ("sensor", True, 3)]
    assert all(c.head.value == "noisy" and c.features.value == "sim" for c in configs)


@pytest.fixture(scope="module")
def tiny_room(tmp_path_factory):
    from neds_slam.datasets.synthetic import write_synthetic_scene

    return write_synthetic_scene(tmp_path_factory.mktemp("ablate_scene"), frames=5, width=48, height=36, seed=1)


def test_table_from_parallel_runs_and_resume(tiny_room, tmp_path):
    """Two workers run the four rows into their own run folders; the markdown table holds each row's
    metrics; a second call finds every run complete and rewrites the same table."""
    extra = {"dataset": {"downscale": 1.0, "stop": None}, "run": {"progress": False, "warmup": False},
             "semantics": {"scff_iterations": 4}}
    path, text = run_table("scff", tiny_room, tmp_path, base="ci", device="cpu", workers=2, extra=extra)
    rows = [line for line in text.splitlines() if line.startswith("| ") and not line.startswith("| row")]
    assert len(rows) == 4 and path.read_text() == text
    for row, line in zip(SCFF_ROWS, rows):
        metrics = json.loads((tmp_path / row.slug / "metrics.json").read_text())
        assert line.startswith(f"| {row.name} | {100 * metrics['miou']:.1f} |")
        uses_features = metrics["semantic_source"]["representation"] == "codes"
        assert metrics["semantic_source"]["simulated"] == (["head", "features"] if uses_features else ["head"])
    stamp = (tmp_path / SCFF_ROWS[0].slug / "metrics.json").stat().st_mtime_ns
    _, again = run_table("scff", tiny_room, tmp_path, base="ci", device="cpu", workers=1, extra=extra)
    assert again == text
    assert (tmp_path / SCFF_ROWS[0].slug / "metrics.json").stat().st_mtime_ns == stamp


def test_unknown_table_and_bad_workers():
    """An unknown table or fewer than one worker is a ValueError naming it."""
    with pytest.raises(ValueError, match="table: expected one of"):
        run_table("nope", None, None, base="ci", device="cpu")
    with pytest.raises(ValueError, match="--workers"):
        run_table("scff", None, None, base="ci", device="cpu", workers=0)
