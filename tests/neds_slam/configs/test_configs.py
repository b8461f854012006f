"""Config loading: presets, `base:` inheritance, errors naming the key's path, resolved-config round trip."""

import dataclasses
import re

import pytest

from neds_slam.configs import ConfigError, DepthErrorMode, SlamConfig, dump_yaml, load_config, preset_names


def test_every_preset_loads():
    """Each shipped preset resolves to a SlamConfig with its own name."""
    names = preset_names()
    assert {"synthetic", "replica", "tum", "scannet"} <= set(names)
    for name in names:
        config = load_config(name)
        assert isinstance(config, SlamConfig) and config.name == name


def test_replica_preset_has_the_papers_settings():
    """The Replica preset carries the paper's iteration counts and learning rates."""
    config = load_config("replica")
    assert (config.tracking.iterations, config.mapping.iterations) == (60, 40)
    assert config.tracking.lr_rotation == config.tracking.lr_translation == 0.0005
    assert config.mapping.lr.colors == 0.005
    assert load_config("scannet").mapping.lr.colors == 0.001


def test_base_inheritance_overrides_key_by_key(tmp_path):
    """A user file with `base: replica` overrides only the keys it names, even inside nested sections."""
    path = tmp_path / "mine.yaml"
    path.write_text("base: replica\nname: mine\nmapping:\n  lr:\n    colors: 0.01\n")
    config = load_config(path)
    assert config.mapping.lr.colors == 0.01
    assert config.mapping.lr.log_radii == 0.005 and config.mapping.iterations == 40


def test_unknown_key_is_reported_with_its_path(tmp_path):
    """A misspelt nested key raises ConfigError naming its dotted path."""
    path = tmp_path / "bad.yaml"
    path.write_text("base: synthetic\nmapping:\n  lr:\n    colours: 0.01\n")
    with pytest.raises(ConfigError, match=r"mapping\.lr\.colours"):
        load_config(path)


def test_an_unknown_key_suggests_the_close_match(tmp_path):
    """A misspelt key names the key it resembles (the message camera.yaml and sweep specs share)."""
    path = tmp_path / "bad.yaml"
    path.write_text("base: synthetic\nmapping:\n  lr:\n    colours: 0.01\n")
    with pytest.raises(ConfigError, match=r"unknown key 'mapping\.lr\.colours' \(did you mean 'colors'\? known at "
                                          r"mapping\.lr: colors, features"):
        load_config(path)


def test_bad_type_is_reported_with_its_path():
    """A value of the wrong type raises ConfigError naming the key's path and the expected type."""
    with pytest.raises(ConfigError, match=r"tracking\.iterations: expected an int"):
        load_config("replica", overrides={"tracking": {"iterations": "sixty"}})
    with pytest.raises(ConfigError, match=r"dataset\.stop: expected an int"):
        load_config("replica", overrides={"dataset": {"stop": 2.5}})
    with pytest.raises(ConfigError, match=r"densify\.depth_error_mode"):
        load_config("replica", overrides={"densify": {"depth_error_mode": "sometimes"}})


def test_base_cycle_is_an_error(tmp_path):
    """Two files naming each other as base raise ConfigError instead of recursing forever."""
    (tmp_path / "a.yaml").write_text("base: b.yaml\n")
    (tmp_path / "b.yaml").write_text("base: a.yaml\n")
    with pytest.raises(ConfigError, match="cycle"):
        load_config(tmp_path / "a.yaml")


def test_a_base_chain_of_a_thousand_files_is_one_error_not_a_recursion(tmp_path):
    """1000 files each naming the next as base was a RecursionError; the chain is bounded (32 files) and
    refused naming the first file; a short chain still loads."""
    for index in range(1000):
        (tmp_path / f"c{index}.yaml").write_text(f"base: c{index + 1}.yaml\n" if index < 999 else "base: ci\n")
    with pytest.raises(ConfigError, match=r"c0.yaml: its 'base:' chain is longer than 32 files"):
        load_config(tmp_path / "c0.yaml")
    assert load_config(tmp_path / "c990.yaml").name == load_config("ci").name


def test_resolved_config_round_trips(tmp_path):
    """The saved resolved config loads back to an equal SlamConfig, and configs are frozen."""
    config = load_config("synthetic", overrides={"densify": {"depth_error_mode": "absolute"}})
    assert config.densify.depth_error_mode is DepthErrorMode.ABSOLUTE
    path = tmp_path / "config.yaml"
    path.write_text(dump_yaml(config))
    assert load_config(path) == config
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.tracking.iterations = 3


def test_every_numeric_key_has_a_range():
    """Each int and float key of the schema (outside the self-checked dataset section) is in RANGES, and
    RANGES names no key the schema lacks."""
    from neds_slam.configs.ranges import RANGES, SELF_CHECKED, numeric_fields

    keys = {key for key, _ in numeric_fields(SlamConfig()) if not key.startswith(SELF_CHECKED)}
    assert keys - set(RANGES) == set()
    assert set(RANGES) - keys == set()


@pytest.mark.parametrize("overrides, message", [
    ({"tracking": {"iterations": -1}}, r"tracking\.iterations: -1 is out of range; allowed: \[0, 1000000\]"),
    ({"mapping": {"every": 0}}, r"mapping\.every: 0 is out of range; allowed: \[1, 10000000\]"),
    ({"map": {"initial_opacity": 1.5}}, r"map\.initial_opacity: 1\.5 is out of range; allowed: \(0, 1\)"),
    ({"tracking": {"lr_translation": float("nan")}}, r"tracking\.lr_translation: nan is out of range"),
    ({"pruning": {"views": {"theta_deg": 95.0}}}, r"pruning\.views\.theta_deg"),
    ({"dataset": {"stride": 0}}, r"dataset\.stride: must be >= 1, got 0"),
])
def test_out_of_range_values_name_the_key_value_and_range(overrides, message):
    with pytest.raises(ValueError, match=message):
        load_config("replica", overrides=overrides)


def test_every_count_key_has_an_upper_bound():
    """No int key of the schema is unbounded above: `tracking.iterations: 1e29` ran forever, a dimension of
    10^9 allocated first (the seeds' bound is 2^63 - 1)."""
    from neds_slam.configs.ranges import RANGES

    ints = [key for key, value in numeric_fields_of_type(int)]
    assert ints and [key for key in ints if RANGES[key].high is None] == []


def numeric_fields_of_type(kind: type) -> list[tuple[str, object]]:
    import typing

    from neds_slam.configs.ranges import SELF_CHECKED, numeric_fields

    def annotation(key: str):
        node, hint = SlamConfig, None
        for part in key.split("."):
            hint = typing.get_type_hints(node)[part]
            node = hint
        return typing.get_args(hint) or (hint,)

    return [(key, value) for key, value in numeric_fields(SlamConfig())
            if not key.startswith(SELF_CHECKED) and kind in annotation(key)]


@pytest.mark.parametrize("text, message", [
    ("tracking:\n  iterations: 100000000000000000000000000000\n",
     "tracking.iterations: 100000000000000000000000000000 is out of range; allowed: [0, 1000000]"),
    ("map:\n  feature_dim: 1000000000\n", "map.feature_dim: 1000000000 is out of range; allowed: [0, 4096]"),
    ("semantics:\n  num_classes: 100000000\n", "semantics.num_classes: 100000000 is out of range; allowed: [2, 65536]"),
])
def test_an_absurd_count_in_a_config_file_is_refused_with_its_bound(tmp_path, text, message):
    """The issue's `tracking.iterations` of 10^29, and absurd sizes, are refused with the key and range."""
    path = tmp_path / "big.yaml"
    path.write_text("base: ci\n" + text)
    with pytest.raises(ConfigError, match=re.escape(message)):
        load_config(path)


def test_a_whole_number_in_exponent_notation_is_an_int(tmp_path):
    """`final_iterations: 3e4` (a float since 1e-3 reads as one) is 30000; 2.5 for an int key is refused, and
    so is 1e17 (beyond 2^53 a float is no exact int); 1e7 is out of range."""
    path = tmp_path / "c.yaml"
    path.write_text("base: ci\nmapping:\n  final_iterations: 3e4\n")
    config = load_config(path)
    assert config.mapping.final_iterations == 30000 and type(config.mapping.final_iterations) is int
    with pytest.raises(ConfigError, match=r"mapping\.final_iterations: expected an int, got float 2\.5"):
        load_config("ci", overrides={"mapping": {"final_iterations": 2.5}})
    path.write_text("base: ci\ntracking:\n  iterations: 1e7\n")
    with pytest.raises(ConfigError, match=r"tracking\.iterations: 10000000 is out of range; allowed: \[0, 1000000\]"):
        load_config(path)
    path.write_text("base: ci\ntracking:\n  iterations: 1e17\n")
    with pytest.raises(ConfigError, match=r"tracking\.iterations: expected an int, got float 1e\+17"):
        load_config(path)


def test_range_bounds():
    from neds_slam.configs.ranges import Range

    assert 0 in Range(0) and -1e-9 not in Range(0)
    assert 0 not in Range(0, open_low=True) and 1 in Range(0, 1) and 1 not in Range(0, 1, open_high=True)
    assert float("inf") not in Range(0) and str(Range(0, 1, open_low=True)) == "(0, 1]"


@pytest.mark.parametrize("key, section", [("mapping.poses.enabled", {"mapping": {"poses": {"enabled": True}}}),
                                          ("loops.enabled", {"loops": {"enabled": True}}),
                                          ("keyframes.mode", {"keyframes": {"mode": "covisibility"}})])
def test_the_back_end_with_the_real_time_mode_is_refused_naming_the_key(key, section):
    """The back end (pose corrections, covisibility keyframes) needs the sequential loop: with run.concurrent
    the config is refused in one line naming the back end's key; either alone is accepted."""
    with pytest.raises(ConfigError, match=rf"^{key}: .*run.concurrent"):
        load_config("tum", overrides={"run": {"concurrent": True}, **section})
    assert load_config("tum", overrides=section) is not None
    assert load_config("tum", overrides={"run": {"concurrent": True}}).run.concurrent
