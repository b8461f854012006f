"""Every command that reads a map (export, render, view) checks it once, in `run_inputs.load_splats`: a map.pt
of wrong shapes or with no Gaussians, and a semantics.pt of another map, are one line naming the file; and
render refuses a device the machine lacks as run, ablate and sweep do."""

from __future__ import annotations

import pytest
import torch

from neds_slam.cli import main
from neds_slam.export import ExportError
from neds_slam.slam.map.gaussian_map import GaussianMap
from tests.neds_slam.export.export_fixtures import make_map, one_line_error

SMALL = ["--width", "16", "--height", "12", "--device", "cpu"]


def _reading_commands(run_dir, tmp_path):
    """(name, argv) of export (PLY and USD) and render of RUN_DIR."""
    return [("export", ["export", str(run_dir), "--ply", str(tmp_path / "x.ply")]),
            ("export", ["export", str(run_dir), "--usd", str(tmp_path / "x.usda")]),
            ("render", ["render", str(run_dir), "--out", str(tmp_path / "r"), *SMALL])]


def _view_error(path) -> str:
    """The ExportError `view` gets when it loads `path` (the scene, before any server starts)."""
    from neds_slam.viewer.saved import load_saved_scene

    with pytest.raises(ExportError) as caught:
        load_saved_scene(path)
    return str(caught.value)


@pytest.mark.parametrize("damage, named", [
    (lambda t: t.__setitem__("means", t["means"][:, :2].clone()), "tensors['means']: expected shape [64, 3], got [64, 2]"),
    (lambda t: t.__setitem__("colors", t["colors"][:10].clone()), "tensors['colors']: expected shape [64, 3], got [10, 3]"),
    (lambda t: t.pop("log_radii"), "no 'log_radii'"),
])
def test_a_map_of_wrong_shapes_is_one_line_in_every_command(run_dir, tmp_path, capsys, damage, named):
    """A map.pt whose means are [N, 2] (or another tensor short or missing) was a broadcasting traceback in
    export and render; each command now names the file and the tensor, and writes nothing."""
    state = torch.load(run_dir / "map.pt", weights_only=True)
    damage(state["tensors"])
    torch.save(state, run_dir / "map.pt")
    for _, argv in _reading_commands(run_dir, tmp_path):
        assert main(argv) == 2
        one_line_error(capsys, str(run_dir / "map.pt"), named)
    assert named in _view_error(run_dir)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_an_empty_map_is_one_line_in_every_command(run_dir, tmp_path, capsys):
    """A map with no Gaussians (a run whose map emptied) crashed export, render and view with 'cannot reshape
    tensor of 0 elements'; each now says the map is empty, as .pt and as .ply."""
    GaussianMap(4, with_labels=True).save(run_dir / "map.pt")
    for name, argv in _reading_commands(run_dir, tmp_path):
        assert main(argv) == 2
        one_line_error(capsys, f"{run_dir / 'map.pt'}: the map has no Gaussians; nothing to {name}")
    assert "the map has no Gaussians; nothing to show" in _view_error(run_dir)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    from neds_slam.export.ply import write_ply
    from neds_slam.export.splats import GaussianSplats

    write_ply(GaussianSplats.from_map(GaussianMap(0)), tmp_path / "empty.ply")
    assert main(["render", "--map", str(tmp_path / "empty.ply"), "--trajectory", "orbit", "--out", str(tmp_path / "r"),
                 *SMALL]) == 2
    one_line_error(capsys, "empty.ply: the map has no Gaussians; nothing to render")


@pytest.mark.parametrize("device, named", [("tpu", "unknown device 'tpu'"), ("mps", "'mps' is not supported"),
                                           ("cuda", "no CUDA device"), ("cpu:x", "unknown device 'cpu:x'")])
def test_render_refuses_a_device_the_machine_lacks_in_one_line(run_dir, tmp_path, capsys, device, named):
    """render --device tpu (and cuda without CUDA) was a traceback; it now gets run's one line, before
    anything is read or written."""
    if device == "cuda" and torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    assert main(["render", str(run_dir), "--out", str(tmp_path / "r"), "--device", device]) == 2
    one_line_error(capsys, "--device: ", named)
    assert not (tmp_path / "r").exists()


def test_a_semantics_file_of_another_map_is_one_line(run_dir, tmp_path, capsys):
    """render --semantic with a semantics.pt decoding 3-d codes for a map of 4-d ones was a traceback from
    the decoder; render and export now name semantics.pt and both sizes."""
    from neds_slam.common import files
    from neds_slam.semantics.codec import CodeDecoder
    from neds_slam.semantics.fusion import SEMANTICS_FILE_VERSION

    decoder = CodeDecoder(3, 5, 16)
    files.torch_save(run_dir / "semantics.pt", {
        "format_version": SEMANTICS_FILE_VERSION, "config": {}, "representation": "codes", "gaussian_dim": 3,
        "num_classes": 5, "class_names": {str(i): f"c{i}" for i in range(5)}, "decoder_hidden": 16,
        "networks": {f"decoder.{k}": v for k, v in decoder.state_dict().items()}})
    assert main(["render", str(run_dir), "--out", str(tmp_path / "r"), "--semantic", *SMALL]) == 2
    one_line_error(capsys, str(run_dir / "semantics.pt"), "decodes 3-d codes", "4 feature channels")
    assert main(["export", str(run_dir), "--ply", str(tmp_path / "x.ply")]) == 2
    one_line_error(capsys, str(run_dir / "semantics.pt"), "decodes 3-d codes")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    # A map without any codes, with --semantic: the same check names the map.
    make_map(16, labels=True).save(run_dir / "map.pt")
    assert main(["render", str(run_dir), "--out", str(tmp_path / "r"), "--semantic", *SMALL]) == 2
    one_line_error(capsys, str(run_dir / "semantics.pt"), "holds no semantic codes")


def test_a_feature_dim_unlike_the_features_is_refused_before_allocating(run_dir, tmp_path, capsys):
    """A map.pt whose feature_dim disagrees with its features (10^9 allocated 12 GB before failing) names
    the key and both sizes, from the file's own tensors, before any map is built."""
    state = torch.load(run_dir / "map.pt", weights_only=True)
    state["feature_dim"] = 10**9
    torch.save(state, run_dir / "map.pt")
    assert main(["export", str(run_dir), "--ply", str(tmp_path / "x.ply")]) == 2
    one_line_error(capsys, str(run_dir / "map.pt"), "tensors['features']: expected shape [64, 1000000000] (feature_dim), "
                                                     "got [64, 4]")


def test_an_empty_trajectory_is_one_line_not_zero_views(run_dir, tmp_path, capsys):
    """A run whose trajectory_est.txt holds no poses rendered '0 views' with exit 0 and exported a camera of
    no frames; both now say the trajectory is empty, and an orbit (which needs none) still renders."""
    (run_dir / "trajectory_est.txt").write_text("# timestamp tx ty tz qx qy qz qw\n")
    for argv in (["render", str(run_dir), "--out", str(tmp_path / "r"), *SMALL],
                 ["export", str(run_dir), "--usd", str(tmp_path / "x.usda")]):
        assert main(argv) == 2
        one_line_error(capsys, str(run_dir / "trajectory_est.txt"), "holds no poses")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    assert main(["render", str(run_dir), "--trajectory", "orbit", "--orbit-frames", "2", "--out", str(tmp_path / "r"),
                 *SMALL]) == 0


def test_a_scale_that_overflows_is_refused_by_render_as_by_export(run_dir, tmp_path, capsys):
    """A log radius of 100 (e^100 is infinite in float32) rendered with exit 0 while export refused it; the
    shared check now refuses it for every command."""
    state = torch.load(run_dir / "map.pt", weights_only=True)
    state["tensors"]["log_radii"][3] = 100.0
    torch.save(state, run_dir / "map.pt")
    for _, argv in _reading_commands(run_dir, tmp_path):
        assert main(argv) == 2
        one_line_error(capsys, str(run_dir / "map.pt"), "scales is not finite at Gaussian 3 of 64")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_intrinsics_out_of_range_are_one_line(run_dir, tmp_path, capsys):
    """An intrinsics.json of 10^6 px sides was the renderer's int32 traceback; it is now out of range, as
    camera.yaml's sides are."""
    import json

    intrinsics = json.loads((run_dir / "intrinsics.json").read_text())
    (run_dir / "intrinsics.json").write_text(json.dumps({**intrinsics, "width": 10**6, "height": 10**6}))
    assert main(["render", str(run_dir), "--out", str(tmp_path / "r"), "--device", "cpu"]) == 2
    one_line_error(capsys, str(run_dir / "intrinsics.json"), "width: 1000000 is out of range; allowed: [1, 16384]")
    (run_dir / "intrinsics.json").write_text(json.dumps({**intrinsics, "fx": 1e30}))
    assert main(["export", str(run_dir), "--usd", str(tmp_path / "x.usda")]) == 2
    one_line_error(capsys, str(run_dir / "intrinsics.json"), "fx: 1e+30 is out of range")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.parametrize("content, named", [
    ({"format_version": 4, "representation": "codes"}, "not a semantics file neds-slam wrote (no 'gaussian_dim' entry)"),
    ([1, 2, 3], "not a semantics file neds-slam wrote (expected its dict)"),
])
def test_a_torch_file_that_is_no_semantics_file_says_so(run_dir, tmp_path, capsys, content, named):
    """A semantics.pt that loads but holds something else was called 'not a torch file, or one cut short'."""
    torch.save(content, run_dir / "semantics.pt")
    assert main(["export", str(run_dir), "--ply", str(tmp_path / "x.ply")]) == 2
    one_line_error(capsys, str(run_dir / "semantics.pt"), named)


def test_a_semantics_file_stating_absurd_sizes_is_refused_before_allocating(run_dir, tmp_path, capsys):
    """A semantics.pt stating 10^9 classes built an 11 GB palette (a MemoryError traceback) before anything
    could say so; each size it states is now held to its config key's range, naming the file."""
    from neds_slam.common import files
    from neds_slam.semantics.fusion import SEMANTICS_FILE_VERSION

    files.torch_save(run_dir / "semantics.pt", {
        "format_version": SEMANTICS_FILE_VERSION, "config": {}, "representation": "label_colors", "gaussian_dim": 4,
        "num_classes": 10**9, "class_names": {}, "decoder_hidden": 16, "networks": None})
    assert main(["render", str(run_dir), "--out", str(tmp_path / "r"), "--semantic", *SMALL]) == 2
    one_line_error(capsys, str(run_dir / "semantics.pt"), "num_classes: 1000000000 is out of range", "[2, 65536]")
