"""A semantic run folder exports each Gaussian's decoded class and code (PLY properties, USD primvars),
and `neds-slam render --semantic` decodes the rendered codes."""

import json

import cv2
import numpy as np
import pytest
import torch
from pxr import Usd, UsdGeom

from neds_slam.common import files
from neds_slam.cli import build_parser
from neds_slam.export import read_ply
from neds_slam.export.usd import CODE_PRIMVAR, INSTANCER_PATH, SEMANTIC_PRIMVAR, SPLATS_PATH
from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.semantics.codec import CodeDecoder
from neds_slam.semantics.fusion import SEMANTICS_FILE_VERSION
from tests.neds_slam.export.export_fixtures import INTRINSICS, small_trajectory, write_tum


@pytest.fixture
def semantic_run(tmp_path):
    """A run folder whose map holds 3-d codes, with a semantics.pt of a seeded decoder over 5 classes."""
    root = tmp_path / "run"
    root.mkdir()
    gen = torch.Generator().manual_seed(0)
    n = 50
    means = torch.cat([torch.rand(n, 2, generator=gen) - 0.5, 2.0 + torch.rand(n, 1, generator=gen)], 1)
    codes = torch.rand(n, 3, generator=gen)
    gmap = GaussianMap.from_tensors(means, torch.full((n,), 0.05), torch.full((n,), 0.9), torch.rand(n, 3, generator=gen),
                                    features=codes)
    gmap.save(root / "map.pt")
    torch.manual_seed(0)
    decoder = CodeDecoder(3, 5, 32)
    state = {"format_version": SEMANTICS_FILE_VERSION, "config": {}, "representation": "codes", "gaussian_dim": 3,
             "num_classes": 5, "class_names": {"0": "unlabeled", "1": "a", "2": "b", "3": "c", "4": "d"},
             "decoder_hidden": 32, "networks": {f"decoder.{k}": v for k, v in decoder.state_dict().items()}}
    files.torch_save(root / "semantics.pt", state)
    (root / "intrinsics.json").write_text(json.dumps(INTRINSICS))
    poses = small_trajectory(2)
    write_tum(root / "trajectory_est.txt", poses, np.array([0.0, 0.1]))
    return root, codes, decoder.classes(codes)


def _cli(argv):
    args = build_parser().parse_args(argv)
    return args.func(args)


def test_ply_keeps_classes_and_codes(semantic_run, tmp_path):
    """The PLY's semantic_label is the decoder's class of each Gaussian's code; feature_* are the codes."""
    root, codes, classes = semantic_run
    assert _cli(["export", str(root), "--ply", str(tmp_path / "m.ply")]) == 0
    splats = read_ply(tmp_path / "m.ply")
    assert torch.equal(splats.labels, classes)
    torch.testing.assert_close(splats.features, codes)


def test_usd_keeps_classes_and_codes(semantic_run, tmp_path):
    """Both USD prims carry semanticClass (int per Gaussian) and semanticCode (3 floats per Gaussian)."""
    root, codes, classes = semantic_run
    assert _cli(["export", str(root), "--usd", str(tmp_path / "m.usda"), "--trajectory", "none"]) == 0
    stage = Usd.Stage.Open(str(tmp_path / "m.usda"))
    for path in (INSTANCER_PATH, SPLATS_PATH):
        primvars = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(path))
        assert np.array_equal(np.array(primvars.GetPrimvar(SEMANTIC_PRIMVAR).Get()), classes.numpy())
        code = primvars.GetPrimvar(CODE_PRIMVAR)
        assert code.GetElementSize() == 3
        np.testing.assert_allclose(np.array(code.Get()).reshape(-1, 3), codes.numpy(), rtol=1e-6)


def test_render_semantic_decodes_rendered_codes(semantic_run, tmp_path):
    """render --semantic writes one palette image per pose whose colours are classes of the decoder."""
    from neds_slam.semantics.palette import palette

    root, _, classes = semantic_run
    out = tmp_path / "renders"
    assert _cli(["render", str(root), "--out", str(out), "--semantic", "--device", "cpu"]) == 0
    images = sorted((out / "semantic").glob("*.png"))
    assert len(images) == 2
    rgb = cv2.imread(str(images[0]))[..., ::-1].reshape(-1, 3)
    table = np.round(palette(5) * 255.0).astype(int)
    seen = {int(np.argmin(np.abs(table - c).sum(1))) for c in np.unique(rgb, axis=0)}
    assert seen - {0} and seen <= set(classes.tolist()) | {0}


def test_render_semantic_without_semantics_file_is_an_error(semantic_run, tmp_path, capsys):
    """--semantic on a run without semantics.pt exits 2 naming the file."""
    root, _, _ = semantic_run
    (root / "semantics.pt").unlink()
    assert _cli(["render", str(root), "--out", str(tmp_path / "r"), "--semantic", "--device", "cpu"]) == 2
    assert "semantics.pt not found" in capsys.readouterr().err


def test_render_semantic_reads_views_as_the_run_did(semantic_run, tmp_path):
    """With `readout: gaussian_classes` in semantics.pt, render --semantic composites each Gaussian's decoded
    class (a one-hot, wsplat called here directly) and takes the class of largest weight; without it
    (files of version 2), the rendered codes are decoded per pixel."""
    import wsplat
    from neds_slam.semantics.palette import palette
    from neds_slam.semantics.codec import CodeBookDecoder
    from neds_slam.semantics.readout import classes_of_weights, one_hot_present

    table = np.round(palette(5) * 255.0).astype(int)
    root, codes, _ = semantic_run
    # The fixed code book over the 5 classes: the random codes fall in several classes and blends of them
    # decode as others, so the two readouts differ.
    state = torch.load(root / "semantics.pt", weights_only=True)
    state = {**state, "decoder": "code_book", "code_book": "sphere", "networks": {}}
    classes = CodeBookDecoder(3, 5, layout="sphere").classes(codes)
    written = {}
    for readout in ("gaussian_classes", "rendered_code"):
        files.torch_save(root / "semantics.pt", {**state, "readout": readout})
        out = tmp_path / readout
        assert _cli(["render", str(root), "--out", str(out), "--semantic", "--device", "cpu"]) == 0
        rgb = cv2.imread(str(sorted((out / "semantic").glob("*.png"))[0]))[..., ::-1].astype(int)
        written[readout] = np.abs(rgb[:, :, None, :] - table[None, None]).sum(-1).argmin(-1)

    g = GaussianMap.load(root / "map.pt").render_tensors()
    world_from_camera = small_trajectory(2)[0]
    camera_from_world = torch.linalg.inv(torch.as_tensor(world_from_camera, dtype=torch.float64)).float()
    K = torch.tensor([[INTRINSICS["fx"], 0, INTRINSICS["cx"]], [0, INTRINSICS["fy"], INTRINSICS["cy"]], [0, 0, 1.0]])
    channels, present = one_hot_present(classes)
    view = wsplat.render(g.means, g.opacities, g.colors.clamp(0, 1), camera_from_world, K, INTRINSICS["width"],
                         INTRINSICS["height"], radii=g.radii, features=channels)
    expected = classes_of_weights(view.features, present).numpy()
    seen = view.alpha.numpy() >= 0.5
    assert seen.any() and np.array_equal(written["gaussian_classes"][seen], expected[seen])
    assert (written["gaussian_classes"][~seen] == 0).all()
    decoded = CodeBookDecoder(3, 5, layout="sphere").classes(wsplat.render(
        g.means, g.opacities, g.colors.clamp(0, 1), camera_from_world, K, INTRINSICS["width"], INTRINSICS["height"],
        radii=g.radii, features=g.features).features).numpy()
    assert np.array_equal(written["rendered_code"][seen], decoded[seen])
    assert (written["rendered_code"][seen] != expected[seen]).any()
