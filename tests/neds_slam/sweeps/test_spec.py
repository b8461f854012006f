"""A sweep spec that cannot run is refused before anything runs, naming the spec file and line."""

import subprocess
import sys
from pathlib import Path

import pytest

from neds_slam.sweeps.plan import plan_runs
from neds_slam.sweeps.spec import SpecError, read_spec, slug

GOOD = """\
datasets:
  - name: room
    synthetic: {frames: 4, width: 32, height: 24}
configs:
  - name: base
    config: ci
    overrides:
      tracking.iterations: 3
"""


def _spec(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    return path


def _error(tmp_path: Path, text: str, *, plan: bool = False) -> str:
    path = _spec(tmp_path, text)
    with pytest.raises(SpecError) as caught:
        spec = read_spec(path)
        if plan:
            plan_runs(spec, tmp_path / "out")
    return str(caught.value)


def test_a_good_spec_plans_its_runs(tmp_path):
    spec = read_spec(_spec(tmp_path, GOOD))
    (run,) = plan_runs(spec, tmp_path / "out")
    assert run.name == "base/room" and run.folder == tmp_path / "out" / "base" / "room"
    assert run.config.tracking.iterations == 3 and run.config.name == "base"
    assert run.config.run.progress is False  # the sweep prints one line per run instead


@pytest.mark.parametrize(("text", "line", "words"), [
    (GOOD + "extra: 1\n", 9, "unknown key 'extra'"),
    (GOOD.replace("    synthetic:", "    colour: red\n    synthetic:"), 3, "unknown key 'colour'"),
    (GOOD.replace("frames: 4", "frames: 1e8"), 3, "synthetic.frames: 100000000 is out of range; allowed: [1, 100000]"),
    (GOOD.replace("frames: 4", "frames: 1000000"), 3, "synthetic.frames: 1000000 is out of range; allowed: [1, 100000]"),
    (GOOD.replace("width: 32, height: 24", "width: 16384, height: 16384"), 3,
     "synthetic.width x synthetic.height: 16384 x 16384 = 268435456 pixels is out of range"),
    (GOOD.replace("    synthetic: {frames: 4, width: 32, height: 24}", "    path: ''"), 3, "path: empty"),
    (GOOD.replace("config: ci", "config: ''"), 6, "config: expected a preset name or a YAML file, got ''"),
    (GOOD.replace("    synthetic:", "    synthetc:"), 3, "unknown key 'synthetc' (did you mean 'synthetic'? known here:"),
    (GOOD.replace("tracking.iterations: 3", "tracking.iterationz: 3"), 8, "did you mean 'iterations'?"),
    (GOOD.replace("tracking.iterations: 3", "tracking.iterationz: 3"), 8, "unknown config key 'tracking.iterationz'"),
    (GOOD.replace("tracking.iterations: 3", "tracking:\n        iterationz: 3"), 9,
     "unknown config key 'tracking.iterationz'"),
    (GOOD.replace("tracking.iterations: 3", "tracking: 3"), 8, "'tracking' is a section"),
    (GOOD.replace("    synthetic: {frames: 4, width: 32, height: 24}", "    path: no/such/folder"), 3,
     "dataset folder not found"),
    (GOOD.replace("    synthetic: {frames: 4, width: 32, height: 24}", "    path: x\n    synthetic: {}"), 2,
     "exactly one of 'path'"),
    (GOOD + "  - name: base\n    config: ci\n", 9, "name 'base' is used twice"),
    (GOOD + "  - name: grid\n    config: ci\n    grid:\n      tracking.iterations: 5\n", 12, "non-empty list"),
    (GOOD.replace("config: ci", "config: no_such_file.yaml"), 6, "config file not found"),
    (GOOD.split("configs:")[0] + "configs: []\n", 4, "'configs' must be a non-empty list"),
])
def test_bad_specs_name_the_line(tmp_path, text, line, words):
    message = _error(tmp_path, text)
    assert message.startswith(f"{tmp_path / 'spec.yaml'}:{line}: "), message
    assert words in message


@pytest.mark.parametrize(("value", "words"), [('"many"', "expected an int"), ("-1", "out of range")])
def test_bad_values_name_their_line_when_the_configs_are_built(tmp_path, value, words):
    text = GOOD.replace("    config: ci\n", "    config: ci\n    grid:\n      mapping.iterations: [2, 3]\n")
    text = text.replace("tracking.iterations: 3", f"tracking.iterations: {value}")
    message = _error(tmp_path, text, plan=True)
    assert message.startswith(f"{tmp_path / 'spec.yaml'}:10: configuration 'base iterations=2' on dataset 'room'"), message
    assert words in message and "tracking.iterations" in message


def test_yaml_syntax_errors_name_the_line(tmp_path):
    message = _error(tmp_path, GOOD + "  - name: [unclosed\n")
    assert message.startswith(f"{tmp_path / 'spec.yaml'}:10: not valid YAML")  # file:line, as every spec error


def test_grids_expand_to_every_combination_with_stable_names(tmp_path):
    text = GOOD.replace("    config: ci\n", "    config: ci\n    grid:\n      tracking.iterations: [4, 6]\n"
                        "      pruning.views.theta_deg: [5.0, 10.0]\n")
    spec = read_spec(_spec(tmp_path, text))
    names = [c.name for c in spec.configs]
    assert names == ["base iterations=4,theta_deg=5.0", "base iterations=4,theta_deg=10.0",
                     "base iterations=6,theta_deg=5.0", "base iterations=6,theta_deg=10.0"]
    configs = [run.config for run in plan_runs(spec, tmp_path / "out")]
    assert [(c.tracking.iterations, c.pruning.views.theta_deg) for c in configs] == [(4, 5.0), (4, 10.0), (6, 5.0), (6, 10.0)]
    assert slug(names[0]) == "base_iterations=4_theta_deg=5.0"


def test_the_cli_refuses_a_bad_spec_in_one_line_and_creates_nothing(tmp_path):
    spec = _spec(tmp_path, GOOD.replace("tracking.iterations: 3", "tracking.iterationz: 3"))
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "neds_slam.cli", "sweep", str(spec), "--out", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().count("\n") == 0 and f"{spec}:8:" in done.stderr
    assert not out.exists()


def test_the_shipped_sweeps_are_the_ablation_tables():
    from neds_slam.sweeps import ablation
    from neds_slam.commands.sweep import spec_path
    from neds_slam.sweeps.spec import nested

    for table in ("scff", "vcvp", "vcvp_theta"):
        spec = read_spec(spec_path(table))
        assert [(c.name, nested(c.overrides)) for c in spec.configs] == \
               [(row.name, row.overrides) for row in ablation.TABLES[table]]
    assert len(read_spec(spec_path("vcvp")).datasets) == 2  # clean and Kinect-like


def test_a_grid_of_a_million_configurations_is_refused_before_it_is_expanded(tmp_path, monkeypatch):
    """A grid of 10^6 configurations was expanded (and each config built) first; now it is counted and
    refused at its line, naming the count and the limit, without making one of them."""
    from neds_slam.sweeps import spec as spec_module

    grid = "".join(f"      tracking.{key}: [{', '.join(str(v) for v in range(1, 11))}]\n"
                   for key in ("iterations", "recovery_iterations", "log_every", "converge_window",
                               "coarse_iterations", "coarse_factor"))
    text = GOOD.replace("    overrides:\n      tracking.iterations: 3\n", "    grid:\n" + grid)
    made = []
    monkeypatch.setattr(spec_module, "ConfigEntry", lambda *a: made.append(a))
    message = _error(tmp_path, text)
    assert message == (f"{tmp_path / 'spec.yaml'}:7: its grid makes 1000000 configurations x 1 dataset(s) make the "
                       "sweep to 1000000 runs, over the limit of 10000; split it into several sweeps")
    assert made == []


def test_the_run_limit_counts_every_configuration_and_dataset(tmp_path):
    """Entries under the limit alone but over it together are refused at the entry that passes it."""
    values = ", ".join(str(v) for v in range(1, 101))
    text = GOOD.replace("    overrides:\n      tracking.iterations: 3\n",
                        f"    grid:\n      tracking.iterations: [{values}]\n      mapping.iterations: [{values}]\n")
    assert len(read_spec(_spec(tmp_path, text)).configs) == 10_000
    message = _error(tmp_path, text + "  - name: one more\n    config: ci\n")
    assert message.startswith(f"{tmp_path / 'spec.yaml'}:10: this configuration x 1 dataset(s) bring the sweep to 10001 runs")


def test_synthetic_sizes_in_exponent_notation_are_ints(tmp_path):
    """`frames: 4e0` in a synthetic entry is the int 4 (exponent numbers read as floats)."""
    spec = read_spec(_spec(tmp_path, GOOD.replace("frames: 4", "frames: 4e0")))
    assert spec.datasets[0].synthetic["frames"] == 4 and type(spec.datasets[0].synthetic["frames"]) is int
