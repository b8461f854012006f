"""`neds-slam ablate`: the SCFF and VCVP tables' rows as separate runs (in worker processes), and their tables."""

import json

import pytest

from neds_slam.sweeps.ablation import SCFF_ROWS, VCVP_ROWS, VCVP_THETA_ROWS, row_config, run_table, vcvp_table
from neds_slam.configs import SemanticRepresentation, ViewPruningMethod, VirtualViews


def test_scff_rows_are_the_papers_table_6():
    """Base_S uses label colours; the SCFF rows differ only in the spatial feature and the encoder."""
    configs = [row_config("synthetic", row).semantics for row in SCFF_ROWS]
    assert configs[0].representation is SemanticRepresentation.LABEL_COLORS
    assert [(c.spatial.value, c.encoder, c.gaussian_dim) for c in configs[1:]] == [
        ("none", False, 32), ("sensor", False, 32), ("sensor", True, 3)]
    assert all(c.head.value == "noisy" and c.features.value == "sim" for c in configs)


def test_vcvp_rows_are_the_papers_table_5():
    """Base, VCVP on 5 and 10 keyframes with A, B, C, and RCVP; all without semantics, on one window size."""
    configs = [row_config("synthetic", row) for row in VCVP_ROWS]
    views = [(c.pruning.views.method, c.pruning.views.keyframes, c.pruning.views.virtual_views) for c in configs]
    assert views[0][0] is ViewPruningMethod.NONE and views[-1][0] is ViewPruningMethod.RCVP
    assert views[1:7] == [(ViewPruningMethod.VCVP, w, v) for w in (5, 10) for v in VirtualViews]
    assert all(not c.semantics.enabled and c.keyframes.window_size == 12 for c in configs)
    assert [row_config("synthetic", r).pruning.views.theta_deg for r in VCVP_THETA_ROWS] == [5.0, 10.0, 15.0, 20.0]


def test_vcvp_table_shows_the_check_only_where_it_ran():
    base = {"ate_rmse_cm": 1.25, "ssim": 0.91234, "psnr": 30.0, "map_mb": 1.5, "num_gaussians": 1000,
            "mapping_ms_per_iter": 10.0}
    vcvp = {**base, "view_check_ms_per_keyframe": 3.25, "view_outliers": 42, "view_checks": 9}
    text = vcvp_table([(VCVP_ROWS[0], base), (VCVP_ROWS[6], vcvp)])
    lines = text.splitlines()
    assert lines[2] == "| Base | 1.250 | 0.9123 | 30.00 | 1.500 | 1000 | 10.0 | n/a | - |"
    assert lines[3] == "| VCVP_w10 C | 1.250 | 0.9123 | 30.00 | 1.500 | 1000 | 10.0 | 3.2 | 42 |"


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
    run_table("scff", tiny_room, tmp_path, base="ci", device="cpu", workers=1, extra=extra, overwrite=True)
    assert (tmp_path / SCFF_ROWS[0].slug / "metrics.json").stat().st_mtime_ns != stamp  # --overwrite reran it


def test_unknown_table_and_bad_workers():
    """An unknown table is a ValueError naming it, fewer than one worker a user error naming the flag."""
    with pytest.raises(ValueError, match="table: expected one of"):
        run_table("nope", None, None, base="ci", device="cpu")
    from neds_slam.common.errors import UserError

    with pytest.raises(UserError, match="--workers: must be >= 1, got 0"):
        run_table("scff", None, None, base="ci", device="cpu", workers=0)


def test_a_folder_of_other_work_is_refused_before_any_row_runs(tiny_room, tmp_path):
    """A non-empty folder that is not an ablation's, and one holding another table's, are refused (nothing
    is written); a folder of run folders and tables from before the marker is taken as an ablation's."""
    from neds_slam.sweeps.ablation import MARKER, claim_folder
    from neds_slam.common.errors import OutputError, UserError

    data = tiny_room
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="not empty and not an ablation's folder"):
        run_table("scff", data, out, base="ci", device="cpu")
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    (out / "notes.txt").unlink()
    (out / MARKER).write_text(json.dumps({"table": "vcvp", "data": str(data.resolve())}))
    with pytest.raises(OutputError, match=r"holds an ablation of other rows, data or settings \(table: 'vcvp' -> 'scff'\)"):
        run_table("scff", data, out, base="ci", device="cpu")
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (legacy / "ablation_scff.md").write_text("| row |\n")
    assert not claim_folder(legacy, {"table": "scff", "data": "x"}, overwrite=False).own
    with pytest.raises(UserError, match="nowhere: dataset folder not found"):  # before any folder is made
        run_table("scff", tmp_path / "nowhere", tmp_path / "new", base="ci", device="cpu")
    assert not (tmp_path / "new").exists()


def test_an_ablation_restarted_with_other_settings_is_refused_before_any_row_runs(tiny_room, tmp_path, monkeypatch):
    """A killed ablation restarted with another --config ran its missing rows with the new settings beside
    finished rows of the old (one table, two configurations); the marker now keeps the rows' settings and
    a restart with others is refused before any row runs, while the same settings continue."""
    from neds_slam.common.errors import OutputError
    from neds_slam.sweeps import ablation

    ran = []
    monkeypatch.setattr(ablation, "_run_row", lambda data, config, out, *rest: ran.append(config) or {})
    monkeypatch.setitem(ablation.FORMATTERS, "scff", lambda rows: "| row |\n")
    out = tmp_path / "out"
    run_table("scff", tiny_room, out, base="ci", device="cpu")
    assert len(ran) == 4
    other = tmp_path / "other.yaml"
    other.write_text("base: ci\ntracking:\n  iterations: 7\n")
    with pytest.raises(OutputError, match=r"holds an ablation of other rows, data or settings \(settings: '[0-9a-f]{16}' -> '[0-9a-f]{16}'\)"):
        run_table("scff", tiny_room, out, base=other, device="cpu")
    assert len(ran) == 4
    run_table("scff", tiny_room, out, base="ci", device="cpu")  # the same settings: it continues
    assert len(ran) == 8
    same = tmp_path / "same.yaml"  # the same settings under another name, and a key a resume may change
    same.write_text("base: ci\nrun:\n  warmup: false\n")
    run_table("scff", tiny_room, out, base=same, device="cpu")
    assert len(ran) == 12
