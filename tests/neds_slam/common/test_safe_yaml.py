"""YAML from the user's files is bounded: an alias (the alias bomb) and a key given twice are refused with
their line, in configs, camera.yaml and sweep specs alike."""

from __future__ import annotations

import pytest
import yaml

from neds_slam.cli import main
from neds_slam.common.errors import yaml_error_text
from neds_slam.common.safe_yaml import dump_yaml, load_yaml


def alias_bomb(levels: int = 12) -> str:
    """A config whose last value would expand to 9**levels items (about 3e11 here)."""
    lines = ["base: ci", "a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines + ["tracking:", f"  iterations: *a{levels - 1}"]) + "\n"


def test_an_alias_is_refused_at_its_line():
    """The first alias stops the load, with its name and line; nothing is expanded."""
    with pytest.raises(yaml.YAMLError) as error:
        load_yaml(alias_bomb())
    assert yaml_error_text(error.value).startswith("found an alias (*a0)") and "line 3" in yaml_error_text(error.value)


@pytest.mark.parametrize("text, key, line", [("a: 1\nb: 2\na: 3\n", "'a'", 3), ("t:\n  x: 1\n  x: 2\n", "'x'", 3),
                                              ("m: {k: 1, k: 2}\n", "'k'", 1)])
def test_a_key_given_twice_is_refused_at_its_second_line(text, key, line):
    """PyYAML keeps the last of two equal keys silently; here it is an error naming the key and line."""
    with pytest.raises(yaml.YAMLError) as error:
        load_yaml(text)
    message = yaml_error_text(error.value)
    assert f"found the key {key} twice" in message and f"at line {line}," in message


def test_plain_yaml_loads_as_the_safe_loader_does():
    """Anchors without aliases, inline merge keys and nested values load unchanged."""
    text = "a: &x 1\nb: [1, {c: 2}]\n<<: {d: 4}\n"
    assert load_yaml(text) == yaml.safe_load(text) == {"a": 1, "b": [1, {"c": 2}], "d": 4}


def test_an_alias_bomb_in_a_config_is_one_line_at_once(tmp_path, capsys):
    """The issue's case: expanded into the error message (38 s, then MemoryError); now one line naming the
    file and the alias's line."""
    config = tmp_path / "bomb.yaml"
    config.write_text(alias_bomb())
    code = main(["run", "--data", str(tmp_path), "--config", str(config), "--out", str(tmp_path / "o"), "--device", "cpu"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "bomb.yaml" in err and "alias" in err and len(err) < 300


def test_a_duplicate_key_in_a_config_names_the_file(tmp_path, capsys):
    """`iterations: 40` above `iterations: 4` ran with 4; now it is refused."""
    config = tmp_path / "dup.yaml"
    config.write_text("base: ci\ntracking:\n  iterations: 40\n  iterations: 4\n")
    code = main(["run", "--data", str(tmp_path), "--config", str(config), "--out", str(tmp_path / "o"), "--device", "cpu"])
    err = capsys.readouterr().err
    assert code == 2 and "dup.yaml" in err and "'iterations' twice" in err and "line 4" in err


def test_a_duplicate_key_in_camera_yaml_is_a_dataset_error(tmp_path):
    """camera.yaml with fx twice is refused at open(), naming the file."""
    from neds_slam import datasets
    from neds_slam.datasets.errors import DatasetError
    from neds_slam.datasets.synthetic import write_synthetic_scene

    scene = write_synthetic_scene(tmp_path / "scene", frames=2, width=16, height=12)
    (scene / "camera.yaml").write_text((scene / "camera.yaml").read_text() + "fx: 100.0\n")
    with pytest.raises(DatasetError, match=r"camera.yaml: not valid YAML \(found the key 'fx' twice"):
        datasets.open(scene)


def test_a_duplicate_key_in_a_sweep_spec_names_file_and_line(tmp_path):
    """A sweep spec's duplicate key is a SpecError '<spec>:<line>: ...' as every spec error is."""
    from neds_slam.sweeps.spec import SpecError, read_spec

    spec = tmp_path / "spec.yaml"
    spec.write_text("datasets:\n  - synthetic: {frames: 2}\nconfigs:\n  - name: a\n    name: b\n")
    with pytest.raises(SpecError, match=rf"^{spec}:5: not valid YAML: found the key 'name' twice"):
        read_spec(spec)


@pytest.mark.parametrize("text", ["a: " + "[" * 3000 + "]" * 3000 + "\n",
                                  # the block forms at 900 levels: 3000 would be over the 1 MB text bound
                                  "".join(" " * i + f"k{i}:\n" for i in range(900)) + " " * 900 + "v: 1\n",
                                  "a:\n" + "".join(" " * (2 * i) + "- \n" for i in range(1, 900))],
                         ids=["flow", "block-mappings", "block-lists"])
def test_nesting_a_few_thousand_levels_deep_is_refused_at_its_line(text):
    """A config nested 3000 levels deep (flow, block mappings, block lists) raised RecursionError; now it is
    a YAML error naming the depth limit and the line where it was passed."""
    with pytest.raises(yaml.YAMLError) as error:
        load_yaml(text)
    message = yaml_error_text(error.value)
    assert message.startswith("nesting deeper than 64 levels") and "at line " in message


def test_nesting_up_to_the_limit_loads():
    """64 levels of nesting load as the safe loader loads them."""
    text = "a: " + "[" * 63 + "1" + "]" * 63 + "\n"
    assert load_yaml(text) == yaml.safe_load(text)


def test_a_deep_config_is_one_line_naming_the_file(tmp_path, capsys):
    """The issue's case through the CLI: one line naming the config file and the line, exit 2."""
    config = tmp_path / "deep.yaml"
    config.write_text("base: ci\ntracking: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n")
    code = main(["run", "--data", str(tmp_path), "--config", str(config), "--out", str(tmp_path / "o"), "--device", "cpu"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "deep.yaml" in err and "nesting deeper than 64 levels" in err


@pytest.mark.parametrize("text, value", [("1e-3", 1e-3), ("1E5", 1e5), ("-2e+4", -2e4), ("+3e2", 300.0), (".5e3", 500.0),
                                         ("2.e-2", 0.02), ("1_000e-3", 1.0)])
def test_exponent_floats_without_a_dot_are_floats(text, value):
    """YAML 1.1 read `1e-3` as the string '1e-3' (a config then said 'expected a float, got str'); our loader
    reads such numbers as floats."""
    loaded = load_yaml(f"x: {text}\n")["x"]
    assert isinstance(loaded, float) and loaded == value


@pytest.mark.parametrize("text", ["e5", "1e", "1e-", "abc1e5", "'1e-3'", "0x1e3"])
def test_what_is_no_exponent_float_stays_as_it_was(text):
    """Words that merely contain an e, a quoted number and hex keep the safe loader's reading."""
    assert load_yaml(f"x: {text}\n") == yaml.safe_load(f"x: {text}\n")


def test_an_exponent_float_in_a_config_camera_yaml_and_sweep_spec(tmp_path):
    """`1e-3` is a float in a config (tracking.lr_translation), camera.yaml (depth_scale) and a sweep spec's
    override alike: the three readers share the loader."""
    from neds_slam.configs import load_config
    from neds_slam.datasets.camera import read_camera_yaml
    from neds_slam.sweeps.yaml_lines import load_lined

    config = tmp_path / "c.yaml"
    config.write_text("base: ci\ntracking:\n  lr_translation: 1e-3\n")
    assert load_config(str(config)).tracking.lr_translation == 1e-3
    camera = tmp_path / "camera.yaml"
    camera.write_text("fx: 2e1\nfy: 20.0\ncx: 7.5\ncy: 5.5\nwidth: 16\nheight: 12\ndepth_scale: 1e3\n")
    assert read_camera_yaml(camera).depth_scale == 1000.0 and read_camera_yaml(camera).fx == 20.0
    spec = tmp_path / "spec.yaml"
    spec.write_text("configs:\n  - name: a\n    overrides: {tracking.lr_translation: 1e-3}\n")
    assert load_lined(spec).data["configs"][0]["overrides"]["tracking.lr_translation"] == 1e-3


def test_a_string_that_looks_like_an_exponent_float_round_trips():
    """dump_yaml quotes the string '1e5' (safe_dump wrote it bare, which now loads as a float)."""
    from neds_slam.common.safe_yaml import dump_yaml

    data = {"name": "1e5", "lr": 1e-3, "n": 3}
    assert load_yaml(dump_yaml(data)) == data


@pytest.mark.parametrize("text, value", [("010", 10), ("007", 7), ("1:30", "1:30"), ("2:05:10", "2:05:10"),
                                         ("0b11", "0b11"), ("-12_000", -12000), ("+7", 7), ("0x1F", 31), ("3", 3)])
def test_integers_read_as_written_not_as_yaml_1_1_octal_or_sexagesimal(text, value):
    """YAML 1.1 read `010` as octal 8 and `1:30` (a sweep's frame range left unquoted) as sexagesimal 90: a
    config meant ten iterations and got eight, a range became a number; now decimal is decimal and
    anything with a colon stays the string written."""
    loaded = load_yaml(f"x: {text}\n")["x"]
    assert loaded == value and type(loaded) is type(value)


def test_strings_that_look_like_yaml_1_1_integers_survive_a_dump():
    """What the dumper writes reads back the same (a frame range '1:30' and a name '010' stay strings)."""
    data = {"frames": "1:30", "name": "010", "other": "08", "negative": "-09", "iterations": 10}
    assert load_yaml(dump_yaml(data)) == data


def test_a_text_over_a_megabyte_is_refused_before_it_is_parsed():
    """A 2 MB config took 17 s of parsing to be refused; a text over MAX_CHARACTERS is refused at once."""
    from neds_slam.common.safe_yaml import MAX_CHARACTERS

    with pytest.raises(yaml.YAMLError, match=r"longer than 1000 kB \(2000 kB\)"):
        load_yaml("# " + "x" * (2 * MAX_CHARACTERS - 2))
    assert load_yaml("a: 1\n" + "# pad\n" * 1000) == {"a": 1}
