"""benchmarks/semantic_profile.py on the small synthetic room with two SCFF steps per keyframe."""

import semantic_profile  # benchmarks/semantic_profile.py (conftest puts benchmarks/ on sys.path)
from tests.benchmarks.rooms import tiny_room
from toolkit.results import read_record


def test_each_step_of_the_semantic_path_is_timed_and_a_keyframe_costs_its_training(tmp_path, capsys):
    """Six timed steps, all positive; a keyframe's frame_inputs (which trains SCFF) costs more than another
    frame's; the profiler's table follows."""
    config = tmp_path / "config.yaml"
    config.write_text("base: synthetic\nsemantics:\n  scff_iterations: 2\n")
    assert semantic_profile.main([str(tiny_room()), "--config", str(config), "--device", "cpu", "--repeats", "1",
                                  "--rows", "3", "--record", str(tmp_path)]) == 0
    assert "Self CPU" in capsys.readouterr().out
    (path,) = tmp_path.glob("*_cpu_semantic_profile.json")
    rows = {row["step"]: row["median_ms"] for row in read_record(path)["rows"]}
    assert len(rows) == 6 and all(ms > 0 for ms in rows.values())
    assert rows["frame_inputs of a keyframe"] > rows["frame_inputs, not a keyframe"]
