"""A semantic run folder exports each Gaussian's decoded class and code (PLY properties, USD primvars),
and `neds-slam render --semantic` decodes the rendered codes."""

import json

import cv2
import numpy as np
import pytest
import torch
from pxr import Usd, UsdGeom

from neds_slam import run_folder
from neds_slam.cli import build_parser
from neds_slam.export import read_ply
from neds_slam.export.usd import CODE_PRIMVAR, INSTANCER_PATH, SEMANTIC_PRIMVAR, SPLATS_PATH
from neds_slam.gaussian_map import GaussianMap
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
    run_folder.torch_save(root / "semantics.pt", state)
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
