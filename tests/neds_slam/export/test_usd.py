"""USD export: read back with pxr, validation, camera animation, modes and bad input."""

import os

import numpy as np
import pytest
import torch
from pxr import Gf, Usd, UsdGeom, UsdVol

from neds_slam.export import CameraIntrinsics, ExportError, GaussianSplats, UsdMode, WorldUp, validate_usd, write_usd
from neds_slam.export.camera_conventions import OPENCV_CAMERA_FROM_USD_CAMERA
from neds_slam.export.splats import SH_C0
from neds_slam.export.usd import CAMERA_PATH, INSTANCER_PATH, SPLATS_PATH

from tests.neds_slam.export.export_fixtures import INTRINSICS, make_map, small_trajectory

CAMERA = CameraIntrinsics(**INTRINSICS)


def _np(attr, time=Usd.TimeCode.Default()):
    return np.asarray(attr.Get(time))


def test_instancer_round_trip(tmp_path, small_map):
    """Positions, scales (k * radius), colors, opacities, identity orientations, labels read back via pxr."""
    path = write_usd(small_map, tmp_path / "m.usdc", mode=UsdMode.INSTANCER, sigma_k=2.0)
    stage = Usd.Stage.Open(str(path))
    instancer = UsdGeom.PointInstancer(stage.GetPrimAtPath(INSTANCER_PATH))
    n = small_map.num_gaussians
    assert len(instancer.GetProtoIndicesAttr().Get()) == n
    np.testing.assert_array_equal(_np(instancer.GetPositionsAttr()), small_map.means.numpy())
    np.testing.assert_allclose(_np(instancer.GetScalesAttr()), 2.0 * small_map.radii[:, None].expand(n, 3).numpy(),
                               rtol=1e-6)
    orientations = instancer.GetOrientationsAttr().Get()
    assert all(q == Gf.Quath(1.0) for q in orientations)
    primvars = UsdGeom.PrimvarsAPI(instancer)
    np.testing.assert_allclose(_np(primvars.GetPrimvar("displayColor")), small_map.colors.numpy(), atol=0)
    np.testing.assert_allclose(_np(primvars.GetPrimvar("displayOpacity")), small_map.opacities.numpy(), rtol=1e-6)
    np.testing.assert_array_equal(_np(primvars.GetPrimvar("semanticClass")), small_map.labels.numpy())
    assert primvars.GetPrimvar("displayColor").GetInterpolation() == UsdGeom.Tokens.vertex
    assert not stage.GetPrimAtPath(SPLATS_PATH)
    sphere = UsdGeom.Sphere(stage.GetPrimAtPath(instancer.GetPrototypesRel().GetTargets()[0]))
    assert sphere.GetRadiusAttr().Get() == 1.0


def test_splat_prim_round_trip(tmp_path, small_map):
    """The ParticleField3DGaussianSplat holds positions, linear scales and opacities, and degree-0 SH."""
    path = write_usd(small_map, tmp_path / "m.usda", mode=UsdMode.SPLATS)
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath(SPLATS_PATH)
    assert prim.IsA(UsdVol.ParticleField3DGaussianSplat)
    n = small_map.num_gaussians
    np.testing.assert_allclose(_np(prim.GetAttribute("positions")), small_map.means.numpy(), rtol=1e-6)
    np.testing.assert_allclose(_np(prim.GetAttribute("scales")), small_map.radii[:, None].expand(n, 3).numpy(),
                               rtol=1e-6)
    np.testing.assert_allclose(_np(prim.GetAttribute("opacities")), small_map.opacities.numpy(), rtol=1e-6)
    assert prim.GetAttribute("radiance:sphericalHarmonicsDegree").Get() == 0
    sh = _np(prim.GetAttribute("radiance:sphericalHarmonicsCoefficients"))
    np.testing.assert_allclose(0.5 + SH_C0 * sh, small_map.colors.numpy(), atol=1e-6)
    assert not stage.GetPrimAtPath(INSTANCER_PATH)


def test_anisotropic_orientations_are_wxyz(tmp_path):
    """A PLY-style rotation (w, x, y, z) arrives in USD with real part w and imaginary (x, y, z)."""
    quats = torch.tensor([[0.5, 0.5, -0.5, 0.5], [0.0, 0.0, 0.0, 2.0]])
    splats = GaussianSplats(torch.zeros(2, 3), torch.log(torch.tensor([[0.1, 0.2, 0.3]] * 2)), quats,
                            torch.zeros(2), torch.full((2, 3), 0.5))
    stage = Usd.Stage.Open(str(write_usd(splats, tmp_path / "a.usda")))
    field = stage.GetPrimAtPath(SPLATS_PATH).GetAttribute("orientations").Get()
    assert field[0] == Gf.Quatf(0.5, 0.5, -0.5, 0.5) and field[1] == Gf.Quatf(0.0, 0.0, 0.0, 1.0)
    inst = UsdGeom.PointInstancer(stage.GetPrimAtPath(INSTANCER_PATH)).GetOrientationsAttr().Get()
    assert inst[0] == Gf.Quath(0.5, 0.5, -0.5, 0.5)
    np.testing.assert_allclose(np.asarray(stage.GetPrimAtPath(SPLATS_PATH).GetAttribute("scales").Get())[1],
                               [0.1, 0.2, 0.3], rtol=1e-6)


def test_both_mode_passes_validation_with_metadata(tmp_path, small_map):
    """The default stage holds both prims under /World, metersPerUnit 1, Y up, and validates without errors."""
    path = write_usd(small_map, tmp_path / "m.usd", trajectory=small_trajectory(3), intrinsics=CAMERA)
    assert validate_usd(path) == []
    stage = Usd.Stage.Open(str(path))
    assert stage.GetDefaultPrim().GetPath() == "/World"
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0 and UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert stage.GetPrimAtPath(INSTANCER_PATH) and stage.GetPrimAtPath(SPLATS_PATH)
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, 2.0)
    assert stage.GetTimeCodesPerSecond() == 30.0  # no timestamps given: the default rate
    bbox = UsdGeom.BBoxCache(Usd.TimeCode.Default(), [UsdGeom.Tokens.default_]).ComputeWorldBound(
        stage.GetPrimAtPath(INSTANCER_PATH)).ComputeAlignedRange()
    assert not bbox.IsEmpty()


def test_validation_reports_errors_on_a_bad_stage(tmp_path):
    """validate_usd is not vacuous: a stage without defaultPrim or metadata yields errors."""
    stage = Usd.Stage.CreateNew(str(tmp_path / "bare.usda"))
    UsdGeom.Xform.Define(stage, "/W")
    stage.Save()
    errors = validate_usd(tmp_path / "bare.usda")
    assert any("defaultPrim" in e for e in errors) and any("upAxis" in e for e in errors)


def test_camera_animation_matches_trajectory(tmp_path, small_map):
    """One transform sample per frame; the USD camera's world pose is the OpenCV pose with flipped y and z."""
    trajectory = small_trajectory(3)
    path = write_usd(small_map, tmp_path / "m.usda", trajectory=trajectory, intrinsics=CAMERA,
                     timestamps=np.array([0.0, 0.04, 0.08]), world_up=WorldUp.POS_Y)
    stage = Usd.Stage.Open(str(path))
    camera = UsdGeom.Camera(stage.GetPrimAtPath(CAMERA_PATH))
    xform_attr = camera.GetPrim().GetAttribute("xformOp:transform")
    assert xform_attr.GetTimeSamples() == [0.0, 1.0, 2.0]
    assert stage.GetTimeCodesPerSecond() == pytest.approx(25.0)
    for frame, pose in enumerate(trajectory):
        world = np.asarray(camera.ComputeLocalToWorldTransform(Usd.TimeCode(frame))).T  # Gf is row-vector
        np.testing.assert_allclose(world, pose @ OPENCV_CAMERA_FROM_USD_CAMERA, atol=1e-12)
        # A point 2 m in front of our camera is in front of the USD camera (its -z axis).
        point_world = pose @ np.array([0.1, -0.2, 2.0, 1.0])
        point_usd_camera = np.linalg.inv(world) @ point_world
        assert point_usd_camera[2] == pytest.approx(-2.0)
    gf_camera = camera.GetCamera(Usd.TimeCode(0))
    assert gf_camera.focalLength / gf_camera.horizontalAperture == pytest.approx(CAMERA.fx / CAMERA.width, rel=1e-6)


def test_world_up_rotates_the_root(tmp_path):
    """With world up -y (OpenCV world) the root turns -y into the stage's +y."""
    stage = Usd.Stage.Open(str(write_usd(make_map(2), tmp_path / "m.usda", world_up=WorldUp.NEG_Y)))
    root = np.asarray(UsdGeom.Xformable(stage.GetPrimAtPath("/World")).ComputeLocalToWorldTransform(0)).T
    np.testing.assert_allclose(root[:3, :3] @ [0.0, -1.0, 0.0], [0.0, 1.0, 0.0])
    stage = Usd.Stage.Open(str(write_usd(make_map(2), tmp_path / "z.usda", world_up=WorldUp.POS_Z)))
    root = np.asarray(UsdGeom.Xformable(stage.GetPrimAtPath("/World")).ComputeLocalToWorldTransform(0)).T
    np.testing.assert_allclose(root[:3, :3] @ [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], atol=1e-15)
    assert np.linalg.det(root[:3, :3]) == pytest.approx(1.0)


def test_empty_map_exports(tmp_path):
    """A map with no Gaussians still gives a valid stage with empty arrays."""
    path = write_usd(make_map(0), tmp_path / "e.usdc")
    assert validate_usd(path) == []
    stage = Usd.Stage.Open(str(path))
    assert len(stage.GetPrimAtPath(SPLATS_PATH).GetAttribute("positions").Get()) == 0


def test_bad_inputs_name_file_and_quantity(tmp_path):
    """Bad extension, NaN opacity, a trajectory without intrinsics or of bad shape: ExportError naming them."""
    gmap = make_map(4)
    with pytest.raises(ExportError, match=r"m\.obj.*\.usd"):
        write_usd(gmap, tmp_path / "m.obj")
    bad = make_map(4)
    bad.opacity_logits[3] = float("nan")
    with pytest.raises(ExportError, match=r"m\.usda: opacities is not finite at Gaussian 3"):
        write_usd(bad, tmp_path / "m.usda")
    with pytest.raises(ExportError, match="without intrinsics"):
        write_usd(gmap, tmp_path / "m.usda", trajectory=small_trajectory(2))
    with pytest.raises(ExportError, match=r"trajectory: expected shape \[F, 4, 4\]"):
        write_usd(gmap, tmp_path / "m.usda", trajectory=np.eye(4), intrinsics=CAMERA)
    with pytest.raises(ExportError, match="missing_dir"):
        write_usd(gmap, tmp_path / "missing_dir" / "m.usda")
    assert os.listdir(tmp_path) == []


def test_failed_export_keeps_the_previous_file(tmp_path, monkeypatch):
    """If USD fails to write, the old stage stays in place and no temporary file is left behind."""
    path = write_usd(make_map(3), tmp_path / "m.usdc")
    before = path.read_bytes()
    monkeypatch.setattr("pxr.Sdf.Layer.Export", lambda self, *a, **k: False)
    with pytest.raises(ExportError, match="could not write"):
        write_usd(make_map(5), path)
    assert path.read_bytes() == before and os.listdir(tmp_path) == ["m.usdc"]


def test_world_up_guessed_from_upright_cameras():
    """Upright cameras give the world's up axis: identity poses -> -y; cameras levelled in a z-up world -> +z."""
    assert WorldUp.from_trajectory(small_trajectory(3)) is WorldUp.NEG_Y
    # OpenCV camera looking along world +x in a z-up world: x_cam = -y_world, y_cam = -z_world, z_cam = +x_world.
    level = np.eye(4)
    level[:3, :3] = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    assert WorldUp.from_trajectory(level[None]) is WorldUp.POS_Z
    flipped = level.copy()
    flipped[:3, :3] = level[:3, :3] @ np.diag([-1.0, -1.0, 1.0])  # the same camera upside down
    assert WorldUp.from_trajectory(flipped[None]) is WorldUp.NEG_Z
    for up in WorldUp:
        rotation = up.stage_from_world()[:3, :3]
        np.testing.assert_allclose(rotation @ up.vector, [0.0, 1.0, 0.0], atol=1e-15)
        assert np.linalg.det(rotation) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="world_from_camera"):
        WorldUp.from_trajectory(np.zeros((0, 4, 4)))
