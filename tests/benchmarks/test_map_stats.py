"""benchmarks/map_stats.py on a hand-made run folder: the map's compositing work against the room's."""

import json

import numpy as np
import map_stats  # benchmarks/map_stats.py (conftest puts benchmarks/ on sys.path)
import pytest
from neds_slam.evaluation.trajectory_io import write_tum
from neds_slam.slam.map.gaussian_map import GaussianMap
from toolkit.results import read_record
from toolkit.scenes import room_at_replica_camera


def test_a_map_that_is_the_room_costs_what_the_room_costs(tmp_path):
    """A run whose map is the room scene itself, seen from the origin, has the room row's work numbers;
    three rows in all, each with some intersections."""
    K, g = room_at_replica_camera(500, 32, 24, "cpu")
    GaussianMap.from_tensors(g["means"], g["radii"], g["opacities"], g["colors"]).save(tmp_path / "map.pt")
    (tmp_path / "intrinsics.json").write_text(json.dumps({"width": 32, "height": 24, "fx": float(K[0, 0]),
                                                          "fy": float(K[1, 1]), "cx": float(K[0, 2]), "cy": float(K[1, 2])}))
    write_tum(tmp_path / "trajectory_est.txt", np.arange(3.0), np.repeat(np.eye(4)[None], 3, axis=0))
    assert map_stats.main([str(tmp_path), "--device", "cpu", "--record", str(tmp_path / "records")]) == 0
    (path,) = (tmp_path / "records").glob("*_cpu_map_stats.json")
    rows = read_record(path)["rows"]
    assert [row["render"] for row in rows] == ["map, middle pose", "map, last pose", "room scene"]
    assert all(row["n"] == 500 and row["intersections_per_px"] > 0 for row in rows)
    for key in ("intersections_per_px", "records_per_tile_mean", "walked_per_px_mean", "alpha_mean"):
        assert rows[0][key] == pytest.approx(rows[2][key], rel=1e-5)


def test_a_folder_without_a_map_is_refused(tmp_path, capsys):
    """A folder that is not a finished run stops with the missing file named, not a traceback."""
    with pytest.raises(SystemExit):
        map_stats.main([str(tmp_path)])
    assert "map.pt: not found" in capsys.readouterr().err
