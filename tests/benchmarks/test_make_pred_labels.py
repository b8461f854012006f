"""benchmarks/make_pred_labels.py: the simulated view-inconsistent head written beside a room's GT labels."""

import json

import make_pred_labels  # benchmarks/make_pred_labels.py (conftest puts benchmarks/ on sys.path)
from neds_slam.datasets.synthetic import write_synthetic_scene


def test_noisier_cells_give_a_lower_miou_and_one_label_file_per_frame(tmp_path, capsys):
    """Every frame gets a semantic_pred label file; flipping more cells lowers the printed mIoU against the GT."""
    room = write_synthetic_scene(tmp_path / "room", frames=3, width=48, height=32, seed=0)
    mious = []
    for cell_flip in ("0.05", "0.6"):
        make_pred_labels.main([str(room), "--cell-flip", cell_flip, "--pixel-flip", "0.0"])
        printed = json.loads(capsys.readouterr().out)
        mious.append(printed["miou"])
    assert len(list((room / "semantic_pred").iterdir())) == 3
    assert 0.0 <= mious[1] < mious[0] <= 1.0
