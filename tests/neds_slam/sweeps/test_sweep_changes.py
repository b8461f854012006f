"""A sweep started again after its spec changed under the same names refuses, naming the spec line and
what differs (it used to say "done (finished earlier)" and summarise the old results); a non-empty folder
that is not a sweep's is refused. The finished runs are written by hand here: no SLAM runs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from neds_slam.configs import dump_yaml
from neds_slam.common.errors import OutputError
from neds_slam.sweeps.ledger import DONE, Ledger
from neds_slam.sweeps.plan import plan_runs
from neds_slam.sweeps.runner import claim_folder, run_sweep
from neds_slam.sweeps.spec import SpecError, read_spec

SPEC = """\
datasets:
  - name: room
    path: room
configs:
  - name: fast
    config: ci
    overrides:
      tracking.iterations: {iterations}
"""


def no_backend():
    raise AssertionError("nothing may run")


@pytest.fixture
def sweep(tmp_path):
    """(spec file, output folder) with a tiny dataset folder beside the spec."""
    from neds_slam.datasets.synthetic import write_synthetic_scene

    write_synthetic_scene(tmp_path / "room", frames=2, width=16, height=12)
    spec = tmp_path / "spec.yaml"
    spec.write_text(SPEC.format(iterations=5))
    return spec, tmp_path / "out"


def finish_by_hand(spec: Path, out: Path, *, dataset_root: Path | None = None) -> None:
    """Write each run of the spec as a completed run folder and record it done in the ledger."""
    ledger = Ledger(out)
    for run in plan_runs(read_spec(spec), out.resolve()):
        run.folder.mkdir(parents=True)
        (run.folder / "config.yaml").write_text(dump_yaml(run.config))
        (run.folder / "intrinsics.json").write_text("{}")
        root = str((dataset_root or run.dataset.path).resolve())
        (run.folder / "metrics.json").write_text(json.dumps({"ate_rmse_cm": 1.0, "dataset": {"root": root}}))
        ledger.set(run.name, DONE, metrics={"ate_rmse_cm": 1.0})


def test_an_unchanged_finished_sweep_is_reported_done(sweep):
    """The check passes runs that match: nothing runs, the run is done."""
    spec, out = sweep
    finish_by_hand(spec, out)
    result = run_sweep(spec, out, no_backend, progress=False)
    assert [row.status for row in result.rows] == ["done"]


def test_a_configuration_changed_under_its_name_is_refused_at_its_line(sweep):
    """The issue's case: tracking.iterations 5 -> 7 under the name 'fast'; refused, naming line 5 (the
    configuration's entry) and the key, and the old run is left as it was."""
    spec, out = sweep
    finish_by_hand(spec, out)
    saved = (out / "fast" / "room" / "config.yaml").read_text()
    spec.write_text(SPEC.format(iterations=7))
    with pytest.raises(SpecError, match=rf"^{spec}:5: configuration 'fast' on dataset 'room': .*another config "
                                        r"\(tracking.iterations: 5 -> 7\); give the changed configuration a new name"):
        run_sweep(spec, out, no_backend, progress=False)
    assert (out / "fast" / "room" / "config.yaml").read_text() == saved


def test_a_dataset_whose_folder_changed_under_its_name_is_refused(sweep, tmp_path):
    """The runs of 'room' were made from another folder: refused rather than reported as this one's."""
    spec, out = sweep
    finish_by_hand(spec, out, dataset_root=tmp_path / "elsewhere")
    with pytest.raises(SpecError, match=r"holds a run of .*elsewhere, not of .*room; give the changed dataset"):
        run_sweep(spec, out, no_backend, progress=False)


def test_a_synthetic_dataset_changed_under_its_name_is_refused_at_its_line(tmp_path):
    """The sweep made 'gen' with 2 frames; the spec now asks 3: refused at the dataset's line."""
    from neds_slam.datasets.synthetic_folder import make_scene_folder, scene_arguments
    from neds_slam.sweeps.runner import make_synthetic_datasets

    spec = tmp_path / "spec.yaml"
    spec.write_text("datasets:\n  - name: gen\n    synthetic: {frames: 3, width: 16, height: 12}\n"
                    "configs:\n  - name: a\n    config: ci\n")
    out = tmp_path / "out"
    runs = plan_runs(read_spec(spec), out)
    make_scene_folder(runs[0].dataset.path, scene_arguments(frames=2, width=16, height=12))
    with pytest.raises(SpecError, match=rf"^{spec}:2: dataset 'gen': .* other arguments \(frames: 2 -> 3\)"):
        make_synthetic_datasets(read_spec(spec), runs)


def test_a_non_empty_folder_that_is_not_a_sweeps_is_refused(sweep):
    """A folder of other files is refused before anything is written into it; the spec itself may be there."""
    spec, out = sweep
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match=r"not empty and not a sweep's folder \(1 entries: notes.txt\)"):
        run_sweep(spec, out, no_backend, progress=False)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    (out / "notes.txt").unlink()
    inside = out / "spec.yaml"  # the spec kept in the sweep's own folder is no obstacle
    inside.write_text(spec.read_text().replace("path: room", f"path: {spec.parent / 'room'}"))
    claim_folder(out, inside, overwrite=False)


@pytest.mark.parametrize("entry, line, words", [
    ("  - synthetic: {frames: -2}", 2, "synthetic.frames: -2 is out of range"),
    ("  - synthetic: {frames: 2, depth_noise_m: .nan}", 2, "synthetic.depth_noise_m: nan is out of range"),
    ("  - synthetic: {frames: two}", 2, "synthetic.frames: expected an integer"),
    ("  - path: room\n    downscale: .nan", 3, "downscale: expected a number >= 1"),
    ("  - path: room\n    type: bogus", 2, "dataset.type: 'bogus' is not one of"),
    ("  - path: room\n    frames: '3:1'", 2, "dataset.stop: must be greater than dataset.start"),
])
def test_spec_errors_name_the_file_and_line(sweep, entry, line, words):
    """Errors that used to come without the promised file:line (or as a traceback when the scene was made)."""
    spec, out = sweep
    spec.write_text(f"datasets:\n{entry}\nconfigs:\n  - name: a\n    config: ci\n")
    with pytest.raises(SpecError) as error:
        run_sweep(spec, out, no_backend, progress=False)
    assert str(error.value).startswith(f"{spec}:{line}: ") and words in str(error.value)
    assert not out.exists()


def test_an_out_that_is_a_file_is_one_line(tmp_path, capsys):
    """`sweep --out FILE` says the folder is a file, as render, synth and ablate do (not a raw 'File exists')."""
    from neds_slam.cli import main

    spec = tmp_path / "spec.yaml"
    spec.write_text("datasets:\n  - name: room\n    synthetic: {frames: 2, width: 32, height: 24}\nconfigs:\n  - name: a\n")
    out = tmp_path / "afile"
    out.write_text("mine")
    assert main(["sweep", str(spec), "--out", str(out)]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and "exists and is not a folder" in err[0], err
    assert out.read_text() == "mine"


def test_a_second_sweep_into_a_live_sweeps_folder_is_refused(sweep):
    """While another process holds the sweep folder (a live sweep), a second sweep into it is refused
    naming the folder and that process's pid, before it reads or writes anything there."""
    from neds_slam.common.locks import LockedError
    from tests.neds_slam.common.test_locks import Holder

    spec, out = sweep
    finish_by_hand(spec, out)
    before = sorted((p.relative_to(out), p.read_bytes()) for p in out.rglob("*") if p.is_file())
    holder = Holder(out.resolve())
    try:
        with pytest.raises(LockedError, match=rf"{out.resolve()}: in use by the run of pid {holder.pid}"):
            run_sweep(spec, out, no_backend, progress=False)
    finally:
        holder.release()
    assert sorted((p.relative_to(out), p.read_bytes()) for p in out.rglob("*") if p.is_file()) == before
