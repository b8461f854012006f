"""Text that is not UTF-8 (a Latin-1 comment, UTF-16, a binary file) is one error naming the file, wherever
the package reads text: configs, camera.yaml, trajectories, sweep specs."""

from __future__ import annotations

import codecs

import pytest

from neds_slam.cli import main
from neds_slam.datasets.errors import DatasetError
from neds_slam.common.text_files import TextFileError, decode_text, read_text

BINARY = bytes(range(256)) * 4


def assert_one_line_error(code: int, err: str, *names: str) -> None:
    assert code == 2, err
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("neds-slam: error: "), err
    for name in names:
        assert name in lines[0], (name, lines[0])


@pytest.mark.parametrize("data, words", [
    ("tracking: 1  # café\n".encode("latin-1"), ["not UTF-8", "0xe9", "line 1", "Latin-1"]),
    ("a: 1\n".encode("utf-16"), ["UTF-16"]),
    (BINARY, ["binary", "line 1"]),
    (b"a: 1\nb: 2\n\xff\n", ["not UTF-8", "line 3"]),
])
def test_text_that_is_not_utf8_says_what_it_is(tmp_path, data, words):
    """Each kind of non-UTF-8 text is a TextFileError (a ValueError) naming the file and what it is."""
    path = tmp_path / "file.yaml"
    path.write_bytes(data)
    with pytest.raises(TextFileError) as error:
        read_text(path)
    assert isinstance(error.value, ValueError) and str(error.value).startswith(f"{path}: ")
    for word in words:
        assert word in str(error.value)


def test_utf8_with_or_without_a_byte_order_mark_reads_as_is():
    """UTF-8 (accents included) decodes unchanged; a BOM, as Windows editors write it, is dropped."""
    assert decode_text("tracking: 1  # café\n".encode()) == "tracking: 1  # café\n"
    assert decode_text(codecs.BOM_UTF8 + b"a: 1\n") == "a: 1\n"


def test_a_latin1_comment_in_a_config_is_one_line(tmp_path, capsys):
    """The issue's case: a Latin-1 comment in --config was a UnicodeDecodeError traceback."""
    config = tmp_path / "mine.yaml"
    config.write_bytes("base: ci\n# réglages\n".encode("latin-1"))
    code = main(["run", "--data", str(tmp_path / "nowhere"), "--config", str(config), "--out", str(tmp_path / "o"),
                 "--device", "cpu"])
    assert_one_line_error(code, capsys.readouterr().err, "mine.yaml", "not UTF-8", "line 2")
    assert not (tmp_path / "o").exists()


def test_a_binary_file_given_as_the_config_is_one_line(tmp_path, capsys):
    """A binary file (an image given as --config by mistake) names itself as binary."""
    config = tmp_path / "photo.yaml"
    config.write_bytes(BINARY)
    code = main(["run", "--data", str(tmp_path), "--config", str(config), "--out", str(tmp_path / "o"), "--device", "cpu"])
    assert_one_line_error(code, capsys.readouterr().err, "photo.yaml", "binary")


@pytest.mark.parametrize("name, data", [("camera.yaml", "a: 1\n".encode("utf-16")), ("traj.txt", BINARY)])
def test_dataset_text_files_are_dataset_errors_naming_the_file(tmp_path, name, data):
    """camera.yaml in UTF-16 and a binary traj.txt are DatasetErrors at open(), naming the file."""
    from neds_slam import datasets
    from neds_slam.datasets.synthetic import write_synthetic_scene

    scene = write_synthetic_scene(tmp_path / "scene", frames=2, width=16, height=12)
    (scene / name).write_bytes(data)
    with pytest.raises(DatasetError, match=rf"{name}: (UTF-16|a binary file)"):
        datasets.open(scene)


def test_a_binary_sweep_spec_is_one_line(tmp_path, capsys):
    """A binary sweep spec names itself, before anything is made."""
    spec = tmp_path / "spec.yaml"
    spec.write_bytes(BINARY)
    code = main(["sweep", str(spec), "--out", str(tmp_path / "out")])
    assert_one_line_error(code, capsys.readouterr().err, "spec.yaml", "binary")
    assert not (tmp_path / "out").exists()


def test_a_latin1_file_read_elsewhere_is_still_one_line(capsys):
    """The fallback for a read outside text_files (a library's): one line, exit 2, no traceback."""
    from neds_slam.cli import run_guarded

    def read_latin1():
        b"caf\xe9".decode("utf-8")

    assert run_guarded(read_latin1) == 2
    assert capsys.readouterr().err.startswith("neds-slam: error: a file is not UTF-8 text")


def test_json_nested_too_deeply_is_a_decode_error_not_a_recursion():
    """100000 nested arrays made json.loads raise RecursionError (a traceback in every command reading
    intrinsics.json, metrics.json, classes.json, sweep_state.json ...); parse_json raises the JSONDecodeError
    their callers already report with the file's name, and still reads ordinary JSON."""
    import json

    from neds_slam.common.text_files import parse_json

    with pytest.raises(json.JSONDecodeError, match="nested too deeply"):
        parse_json("[" * 100000 + "]" * 100000)
    assert parse_json('{"a": [1, {"b": 2}]}') == {"a": [1, {"b": 2}]}


def test_a_deeply_nested_intrinsics_file_is_one_line_in_render(tmp_path, capsys):
    """render of a run whose intrinsics.json is nested 100000 deep: one line naming the file."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "intrinsics.json").write_text("[" * 100000 + "]" * 100000)
    from tests.neds_slam.export.export_fixtures import make_map

    make_map(16).save(run / "map.pt")
    (run / "trajectory_est.txt").write_text("0 0 0 0 0 0 0 1\n")
    assert main(["render", str(run), "--out", str(tmp_path / "r"), "--device", "cpu"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "intrinsics.json" in lines[0] and "nested too deeply" in lines[0], lines
