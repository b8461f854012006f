"""Every numeric option of every command has a range: a value outside it is one line naming the option and
the range, before the command reads or writes anything."""

from __future__ import annotations

import argparse

import pytest

from neds_slam.cli import main
from neds_slam.commands.options import OptionError, check_options
from neds_slam.common.value_range import POSITIVE, Range


@pytest.mark.parametrize("args, flag, allowed", [
    (["ablate", "scff", "--data", "D", "--out", "O", "--workers", "0"], "--workers", "[1, 1024]"),
    (["sweep", "vcvp", "--out", "O", "--workers", "0"], "--workers", "[1, 1024]"),
    (["sweep", "vcvp", "--out", "O", "--workers", "1000000"], "--workers", "[1, 1024]"),
    (["calibrate-color", "D", "--count", "0"], "--count", "[1, inf)"),
    (["view", "D", "--max-splats", "0"], "--max-splats", "[1, inf)"),
    (["export", "R", "--ply", "x.ply", "--sigma-k", "-1"], "--sigma-k", "(0, 100]"),
    (["synth", "O", "--hole-fraction", "nan"], "--hole-fraction", "[0, 1)"),
])
def test_each_commands_options_are_checked_first(tmp_path, monkeypatch, capsys, args, flag, allowed):
    """The folders named do not exist: the range is what stops each command, and nothing is created."""
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"neds-slam: error: {flag}: ") and f"allowed: {allowed}" in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


def test_unset_options_pass_and_nan_and_infinity_never_do():
    """None (an option left out) is not checked; NaN and infinity are outside every range, open or not."""
    check_options(argparse.Namespace(orbit_radius=None), {"--orbit-radius": POSITIVE})
    for value in (float("nan"), float("inf"), -float("inf")):
        with pytest.raises(OptionError, match="--x: .* is out of range"):
            check_options(argparse.Namespace(x=value), {"--x": Range()})


@pytest.mark.parametrize("args, flag", [
    (["run", "--data", "", "--out", "O"], "--data"),
    (["run", "--data", "D", "--out", ""], "--out"),
    (["run", "--data", "D", "--config", " "], "--config"),
    (["export", "", "--ply", "x.ply"], "run_dir"),
    (["export", "R", "--ply", ""], "--ply"),
    (["export", "R", "--usd", "", "--map", "m.pt"], "--usd"),
    (["render", "R", "--out", ""], "--out"),
    (["render", "", "--out", "O"], "run_dir"),
    (["render", "R", "--out", "O", "--video", ""], "--video"),
    (["synth", ""], "OUT_DIR"),
    (["ablate", "scff", "--data", "D", "--out", ""], "--out"),
    (["ablate", "scff", "--data", "D", "--out", "O", "--config", ""], "--config"),
    (["sweep", "", "--out", "O"], "spec"),
    (["sweep", "vcvp", "--out", ""], "--out"),
    (["view", ""], "path"),
    (["calibrate-color", ""], "data"),
])
def test_an_empty_path_is_refused_instead_of_meaning_the_current_folder(tmp_path, monkeypatch, capsys, args, flag):
    """`--out ''` (an unset variable) wrote into the current folder; every path option now refuses it in one
    line naming the option, and nothing is created."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_:
        main(args)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.count("\n") == 1, err
    assert err.startswith("neds-slam: error: ") and f"argument {flag}: " in err and "empty" in err, err
    assert list(tmp_path.iterdir()) == []
