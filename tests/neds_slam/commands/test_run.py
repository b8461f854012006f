"""`neds-slam run`: flag parsing, the config it resolves, and the command line end to end on a tiny scene."""

import argparse

import pytest

from neds_slam.cli import build_parser
from neds_slam.commands.run import parse_frames, resolve_config


def test_parse_frames():
    """A:B:S parses with any part empty, and a bad stride is refused."""
    assert parse_frames("10:50:2") == (10, 50, 2)
    assert parse_frames("::3") == (None, None, 3)
    assert parse_frames("5") == (5, None, None)
    with pytest.raises(argparse.ArgumentTypeError):
        parse_frames("1:2:0")
    with pytest.raises(argparse.ArgumentTypeError):
        parse_frames("a:b")


def test_flags_reach_the_dataset_config(tmp_path):
    """--frames and --downscale land in the resolved config's dataset section; --config picks the preset."""
    args = build_parser().parse_args(["run", "--data", str(tmp_path), "--config", "tum", "--frames", "2:20:3",
                                      "--downscale", "2", "--no-progress"])
    config = resolve_config(args, tmp_path)
    assert config.name == "tum"
    assert (config.dataset.start, config.dataset.stop, config.dataset.stride, config.dataset.downscale) == (2, 20, 3, 2.0)
    assert config.run.progress is False
    assert args.func.__module__ == "neds_slam.commands.run"


def test_cli_runs_a_tiny_scene(tmp_path, capsys):
    """`neds-slam run` on a 4-frame scene writes metrics.json and prints the metrics table."""
    from neds_slam.datasets.synthetic import write_synthetic_scene

    scene = write_synthetic_scene(tmp_path / "scene", frames=4, width=48, height=32, seed=1)
    config = tmp_path / "tiny.yaml"
    config.write_text("base: ci\ndataset:\n  downscale: 1.0\ntracking:\n  iterations: 5\nmapping:\n  iterations: 5\n")
    code = build_parser().parse_args(["run", "--data", str(scene), "--config", str(config), "--out", str(tmp_path / "run"),
                                      "--device", "cpu", "--no-progress"])
    assert code.func(code) == 0
    assert (tmp_path / "run" / "metrics.json").is_file()
    assert "ate_rmse_cm" in capsys.readouterr().out


def test_dataset_type_flag_forces_the_layout(tmp_path):
    """--dataset-type sets dataset.type in the resolved config and picks that layout's preset."""
    import argparse as _argparse

    from neds_slam.commands.run import add_run_arguments, resolve_config

    parser = _argparse.ArgumentParser()
    add_run_arguments(parser, data_required=True)
    args = parser.parse_args(["--data", str(tmp_path), "--dataset-type", "tum"])
    config = resolve_config(args, tmp_path)
    assert config.dataset.type == "tum"
    assert config.name == "tum"
    with pytest.raises(SystemExit):
        parser.parse_args(["--data", str(tmp_path), "--dataset-type", "kitti"])
