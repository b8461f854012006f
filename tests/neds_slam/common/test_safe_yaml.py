"""YAML from the user's files is bounded: an alias (the alias bomb) and a key given twice are refused with
their line, in configs, camera.yaml and sweep specs alike."""

from __future__ import annotations

import pytest
import yaml

from neds_slam.cli import main
from neds_slam.common.errors import yaml_error_text
from neds_slam.common.safe_yaml import load_yaml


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
