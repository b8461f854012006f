"""benchmarks/toolkit/results.py: the record schema's validator, writer, reader and the filling of machine and tree."""

import json
import subprocess

import pytest
from toolkit import results
from toolkit.results import SCHEMA, file_name, file_name_problems, read_record, record, validate_record, write_record

_GPU = {"device": "NVIDIA H100 80GB HBM3", "kind": "gpu"}


def _good() -> dict:
    return {
        "schema": SCHEMA,
        "benchmark": "render",
        "date": "2026-12-16",
        "machine": dict(_GPU),
        "tree": "38f261a",
        "command": "python benchmarks/render.py --sizes 1000000",
        "rows": [{"case": "1M fwd+bwd", "median_ms": 2.51, "culled": True, "note": None}],
        "notes": "free text",
        "artefacts": ["2026-12-16_h100_render/"],
    }


def test_a_good_record_passes():
    """The schema's own example has no problem, with and without the optional keys."""
    assert validate_record(_good()) == []
    bare = _good()
    del bare["notes"], bare["artefacts"]
    assert validate_record(bare) == []


@pytest.mark.parametrize("key", ["schema", "benchmark", "date", "machine", "tree", "command", "rows"])
def test_each_missing_key_is_named(key):
    """A record without a required key gets exactly one problem, which names that key."""
    obj = _good()
    del obj[key]
    assert validate_record(obj) == [f"{key}: missing"]


@pytest.mark.parametrize("key, value", [
    ("schema", "wsplat-bench/0"),
    ("benchmark", "Render Speed"),
    ("date", "2026-13-01"),
    ("date", "16 Dec 2026"),
    ("machine", "H100"),
    ("tree", "HEAD"),
    ("tree", "38f261"),
    ("command", ""),
    ("rows", []),
    ("rows", {"median_ms": 1.0}),
    ("notes", 3),
    ("artefacts", "folder/"),
])
def test_each_ill_typed_key_is_named(key, value):
    """A required or optional key of the wrong type or form gets a problem that starts with its name."""
    obj = _good()
    obj[key] = value
    problems = validate_record(obj)
    assert len(problems) == 1 and problems[0].startswith(f"{key}:"), problems


@pytest.mark.parametrize("machine, named", [
    ({"device": "NVIDIA H100"}, "machine.kind: missing"),
    ({"kind": "gpu"}, "machine.device: missing"),
    ({"device": "NVIDIA H100", "kind": "tpu"}, "machine.kind:"),
    ({"device": "NVIDIA H100", "kind": "gpu", "ram": "80GB"}, "machine.ram: unknown key"),
    ({"device": "", "kind": "cpu"}, "machine.device:"),
])
def test_machine_problems_name_the_sub_key(machine, named):
    """A machine without device or kind, with an unknown kind or key, or an empty device, is named by its sub-key."""
    obj = _good()
    obj["machine"] = machine
    problems = validate_record(obj)
    assert len(problems) == 1 and problems[0].startswith(named), problems


def test_rows_must_be_flat_and_finite_and_unknown_keys_are_named():
    """A nested row value, a NaN, an empty row and an unknown top-level key are each named."""
    obj = _good()
    obj["rows"] = [{"case": "a", "times_ms": [1.0, 2.0]}, {"median_ms": float("nan")}, {}]
    obj["extra"] = 1
    problems = validate_record(obj)
    assert any(p.startswith("rows[0].times_ms:") for p in problems)
    assert any(p.startswith("rows[1].median_ms:") for p in problems)
    assert any(p.startswith("rows[2]:") for p in problems)
    assert "extra: unknown key" in problems
    assert len(problems) == 4


def test_artefacts_must_stay_inside_the_results_folder():
    """An absolute artefact path or one climbing out with .. is refused."""
    obj = _good()
    obj["artefacts"] = ["/tmp/x", "../elsewhere", "ok/"]
    problems = validate_record(obj)
    assert [p.split(":")[0] for p in problems] == ["artefacts[0]", "artefacts[1]"]


def test_write_then_read_round_trips_under_the_schema_name(tmp_path):
    """A record written into a folder lands under <date>_<machine>_<benchmark>_<label>.json and reads back equal."""
    path = write_record(tmp_path, _good(), label="default")
    assert path.name == "2026-12-16_h100_render_default.json"
    assert read_record(path) == _good()
    assert file_name_problems(path, _good()) == []
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary file left behind


def test_an_existing_file_is_not_replaced_without_overwrite(tmp_path):
    """A second write to the same name raises and leaves the first record; overwrite=True replaces it."""
    first = write_record(tmp_path, _good())
    second = _good()
    second["rows"] = [{"case": "other", "median_ms": 9.0}]
    with pytest.raises(FileExistsError):
        write_record(tmp_path, second)
    assert read_record(first)["rows"] == _good()["rows"]
    write_record(tmp_path, second, overwrite=True)
    assert read_record(first)["rows"] == second["rows"]
    assert len(list(tmp_path.iterdir())) == 1


def test_a_bad_record_or_a_mismatched_name_is_not_written(tmp_path):
    """The writer refuses a record that breaks the schema, and a file name whose date or machine is not the record's."""
    bad = _good()
    del bad["tree"]
    with pytest.raises(ValueError, match="tree: missing"):
        write_record(tmp_path, bad)
    with pytest.raises(ValueError, match="date"):
        write_record(tmp_path / "2026-12-17_h100_render.json", _good())
    with pytest.raises(ValueError, match="machine"):
        write_record(tmp_path / "2026-12-16_cpu_render.json", _good())
    assert list(tmp_path.iterdir()) == []


def test_read_record_names_the_file(tmp_path):
    """Reading a file that is not JSON, or breaks the schema, raises ValueError naming the file and the key."""
    broken = tmp_path / "2026-12-16_h100_render.json"
    broken.write_text("{not json")
    with pytest.raises(ValueError, match=str(broken.name)):
        read_record(broken)
    obj = _good()
    obj["rows"] = []
    broken.write_text(json.dumps(obj))
    with pytest.raises(ValueError, match=f"{broken.name}.*rows:"):
        read_record(broken)


def test_file_names_are_checked_against_the_content():
    """A name without the pattern, or whose benchmark is not the record's, is a problem; a label is allowed."""
    assert file_name_problems("2026-12-16_h100_render_3m.json", _good()) == []
    assert file_name_problems("render.json", _good())
    assert file_name_problems("2026-12-16_h100_slam_iteration.json", _good())
    assert file_name_problems("2026-12-16_h100_renderx.json", _good())
    with pytest.raises(ValueError, match="label"):
        file_name(_good(), "Bad Label")


def test_machine_slugs():
    """A CPU is cpu, an H100 or H200 card is its family, an unnamed card is gpu."""
    assert results.machine_slug({"device": "2-core CPU", "kind": "cpu"}) == "cpu"
    assert results.machine_slug({"device": "NVIDIA H200", "kind": "gpu"}) == "h200"
    assert results.machine_slug(_GPU) == "h100"
    assert results.machine_slug({"device": "Some Card", "kind": "gpu"}) == "gpu"


def test_record_fills_date_machine_and_tree_from_the_process(monkeypatch):
    """record() without machine/tree/date takes the CPU (no CUDA here), today's date and git's HEAD of this checkout."""
    monkeypatch.setattr("torch.cuda.is_available", lambda: False)
    obj = record("render", [{"case": "a", "median_ms": 1.0}], command="python benchmarks/render.py")
    assert obj["machine"]["kind"] == "cpu"
    assert obj["machine"]["device"].endswith("-core CPU")
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=results._repository_root(),
                          capture_output=True, text=True, check=True).stdout.strip()
    assert obj["tree"] in (head, head + "+dirty")
    assert validate_record(obj) == []


def test_current_tree_marks_tracked_changes_dirty(tmp_path):
    """In a fresh repository the tree is the short HEAD; a change to a tracked file adds +dirty, an untracked file does not."""
    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "a.txt").write_text("1")
    git("add", "a.txt")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "one")
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=tmp_path, capture_output=True, text=True,
                          check=True).stdout.strip()
    (tmp_path / "untracked.txt").write_text("x")
    assert results.current_tree(tmp_path) == head
    (tmp_path / "a.txt").write_text("2")
    assert results.current_tree(tmp_path) == head + "+dirty"


def test_current_tree_outside_git_asks_for_tree(tmp_path):
    """Outside a git checkout the tree cannot be told, and the error says to pass tree=."""
    with pytest.raises(RuntimeError, match="tree="):
        results.current_tree(tmp_path)


def test_record_refuses_a_bad_field():
    """record() raises on a field that breaks the schema, naming it."""
    with pytest.raises(ValueError, match="tree:"):
        record("render", [{"median_ms": 1.0}], command="x", machine=_GPU, tree="not-a-commit", date="2026-12-16")
