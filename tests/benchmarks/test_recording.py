"""benchmarks/toolkit/recording.py: --record writes a valid record whose command reproduces the call."""

import argparse

from toolkit.recording import add_record_option, command_line, write_if_asked
from toolkit.results import read_record


def test_no_record_asked_writes_nothing(tmp_path):
    """Without --record nothing is written and None comes back."""
    assert write_if_asked(None, "render", [{"n": 1}], script="render.py", argv=[]) is None
    assert list(tmp_path.iterdir()) == []


def test_the_record_names_the_script_quotes_its_arguments_and_takes_bench_tree(tmp_path, monkeypatch):
    """--record DIR writes <date>_<machine>_<benchmark>.json there; the command quotes an argument with a
    space; BENCH_TREE names the measured commit when set."""
    parser = argparse.ArgumentParser()
    add_record_option(parser)
    args = parser.parse_args(["--record", str(tmp_path / "new")])
    monkeypatch.setenv("BENCH_TREE", "abcdef1")
    path = write_if_asked(args.record, "render", [{"n": 3, "median_ms": 1.5}], script="/x/benchmarks/render.py",
                          argv=["--label", "a b"])
    obj = read_record(path)
    assert path.parent == tmp_path / "new" and path.name.endswith("_render.json")
    assert obj["command"] == "python benchmarks/render.py --label 'a b'" == command_line("render.py", ["--label", "a b"])
    assert obj["tree"] == "abcdef1" and obj["rows"] == [{"n": 3, "median_ms": 1.5}]
