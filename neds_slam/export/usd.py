"""Export a map (and optionally the camera trajectory) to one USD stage.

Stage layout (root prim `/World`, the stage's defaultPrim):

    /World                    Xform; its fixed transform turns the map's world frame into the stage's
                              Y-up frame (see `WorldUp`)
      /World/Instancer        UsdGeom.PointInstancer, one unit-sphere prototype (mode INSTANCER or BOTH)
        Prototypes/Sphere     radius 1; instance scales = k * standard deviations
      /World/Splats           UsdVol.ParticleField3DGaussianSplat (mode SPLATS or BOTH)
      /World/Camera           UsdGeom.Camera, its transform sampled once per trajectory frame

Arrays are authored from numpy through `Vt.*Array.FromNumpy`; nothing loops over Gaussians in Python.
"""

from __future__ import annotations

import enum
import errno
import os
import re
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdVol, Vt

from neds_slam.export.atomic import atomic_path, write_failure
from neds_slam.export.camera_conventions import CameraIntrinsics, usd_lens, world_from_usd_camera
from neds_slam.export.errors import ExportError
from neds_slam.export.splats import SH_C0, GaussianSplats, as_splats

ROOT_PATH = "/World"
INSTANCER_PATH = "/World/Instancer"
SPLATS_PATH = "/World/Splats"
CAMERA_PATH = "/World/Camera"
SEMANTIC_PRIMVAR = "semanticClass"
#: Each Gaussian's semantic code (the map's feature vector), D floats per Gaussian (elementSize D).
CODE_PRIMVAR = "semanticCode"
DEFAULT_SIGMA_K = 2.0
_SUFFIXES = (".usd", ".usda", ".usdc")


class UsdMode(enum.Enum):
    """Which representations of the Gaussians the stage holds."""

    INSTANCER = "instancer"  # UsdGeom.PointInstancer of spheres: opens in every USD tool
    SPLATS = "splats"        # UsdVol.ParticleField3DGaussianSplat: drawn as Gaussians by splat-aware renderers
    BOTH = "both"            # both, side by side under /World


class WorldUp(enum.Enum):
    """Which direction of the map's world frame is up; the stage is Y-up and /World rotates into it."""

    NEG_Y = "-y"  # OpenCV-style world (e.g. the first camera's frame): y points down
    POS_Y = "+y"
    POS_Z = "+z"  # e.g. the synthetic room and Replica's mesh frame
    NEG_Z = "-z"

    def stage_from_world(self) -> np.ndarray:
        """[4, 4] rotation (column vectors) taking this world frame to the Y-up stage frame."""
        if self is WorldUp.NEG_Y:  # half turn about x: y -> -y, z -> -z
            return np.diag([1.0, -1.0, -1.0, 1.0])
        if self is WorldUp.POS_Z:  # quarter turn about x: z -> y, y -> -z
            return np.array([[1.0, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]])
        if self is WorldUp.NEG_Z:  # quarter turn about x the other way: -z -> y, y -> z
            return np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
        return np.eye(4)

    @property
    def vector(self) -> np.ndarray:
        """[3] the up direction in world coordinates."""
        return {WorldUp.NEG_Y: np.array([0.0, -1.0, 0.0]), WorldUp.POS_Y: np.array([0.0, 1.0, 0.0]),
                WorldUp.POS_Z: np.array([0.0, 0.0, 1.0]), WorldUp.NEG_Z: np.array([0.0, 0.0, -1.0])}[self]

    @classmethod
    def from_trajectory(cls, world_from_camera: np.ndarray) -> "WorldUp":
        """Guess the world's up axis from camera poses, assuming they are held roughly upright.

        An upright OpenCV camera's -y axis points up, so the mean of the cameras' -y axes in the world frame,
        snapped to the nearest of the candidate axes, is the guess.

        Args:
            world_from_camera: [F, 4, 4] poses, OpenCV camera axes; F >= 1.
        """
        world_from_camera = np.asarray(world_from_camera, dtype=np.float64)
        if world_from_camera.ndim != 3 or world_from_camera.shape[1:] != (4, 4) or len(world_from_camera) == 0:
            raise ValueError(f"world_from_camera: expected shape [F >= 1, 4, 4], got {list(world_from_camera.shape)}")
        camera_up = -world_from_camera[:, :3, 1].mean(axis=0)
        return max(cls, key=lambda up: float(up.vector @ camera_up))


def write_usd(map_or_splats, path: str | os.PathLike, *, trajectory: np.ndarray | None = None,
              intrinsics: CameraIntrinsics | None = None, timestamps: np.ndarray | None = None,
              mode: UsdMode = UsdMode.BOTH, world_up: WorldUp = WorldUp.NEG_Y,
              sigma_k: float = DEFAULT_SIGMA_K) -> Path:
    """Write the Gaussians (and the camera trajectory) as a USD stage, atomically.

    Args:
        map_or_splats: a `GaussianMap` or `GaussianSplats`.
        path: destination `.usd` (binary crate), `.usdc` or `.usda` (text); its folder must exist.
        trajectory: [F, 4, 4] `world_from_camera` per frame, OpenCV camera axes, metres; exported as an
            animated camera with one time sample per frame (time code = frame index). Needs `intrinsics`.
        intrinsics: the pinhole camera of the trajectory, expressed as USD lens attributes by `usd_lens`.
        timestamps: [F] seconds of the frames; sets timeCodesPerSecond from their median spacing (else 30).
        mode: which representations to write (`UsdMode`).
        world_up: which axis of the map's world frame is up (the stage is Y-up, metersPerUnit = 1).
        sigma_k: instancer sphere radius in standard deviations (2: spheres show the 2-sigma extent).

    Returns:
        `path` as a Path.

    Raises:
        ExportError: bad extension, non-finite values (naming the quantity), missing intrinsics, or a path
            that cannot be written. A failed export leaves any previous file at `path` untouched.
    """
    path = Path(path)
    if path.suffix not in _SUFFIXES:
        raise ExportError(f"{path}: USD file name must end in {', '.join(_SUFFIXES)}")
    mode = UsdMode(mode)
    world_up = WorldUp(world_up)
    splats = as_splats(map_or_splats)
    arrays = _splat_arrays(path, splats)
    if trajectory is not None:
        trajectory = np.asarray(trajectory, dtype=np.float64)
        if trajectory.ndim != 3 or trajectory.shape[1:] != (4, 4):
            raise ExportError(f"{path}: trajectory: expected shape [F, 4, 4], got {list(trajectory.shape)}")
        if not np.isfinite(trajectory).all():
            raise ExportError(f"{path}: trajectory: non-finite pose at frame "
                              f"{int(np.flatnonzero(~np.isfinite(trajectory).reshape(len(trajectory), -1).all(1))[0])}")
        if intrinsics is None:
            raise ExportError(f"{path}: trajectory given without intrinsics")

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    root = UsdGeom.Xform.Define(stage, ROOT_PATH)
    stage.SetDefaultPrim(root.GetPrim())
    root.AddTransformOp().Set(_gf_matrix(world_up.stage_from_world()))
    stage.GetRootLayer().customLayerData = {"creator": "neds_slam.export.write_usd",
                                            "numGaussians": splats.num_gaussians}
    if mode in (UsdMode.INSTANCER, UsdMode.BOTH):
        _define_instancer(stage, arrays, sigma_k)
    if mode in (UsdMode.SPLATS, UsdMode.BOTH):
        _define_splats(stage, arrays)
    if trajectory is not None:
        _define_camera(stage, trajectory, intrinsics, timestamps)
    else:
        stage.SetStartTimeCode(0.0)
        stage.SetEndTimeCode(0.0)

    with atomic_path(path) as tmp:
        try:
            written = stage.GetRootLayer().Export(str(tmp))
        except Tf.ErrorException as error:  # a full disk: USD's C++ errors, naming the temporary file
            raise write_failure(path, usd_write_problem(error)) from None
        if not written:
            raise write_failure(path, "USD could not write the layer")
    return path


#: The reasons of a failed write as the C library words them, looked for in USD's error text.
_OS_REASONS = tuple(os.strerror(code) for code in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS,
                                                   errno.EACCES, errno.EIO))


def usd_write_problem(error: Exception) -> str:
    """What a `Tf.ErrorException` from `Sdf.Layer.Export` says went wrong, in one line: the system's reason
    (`No space left on device`) where USD names one, else its first error's own words."""
    text = str(error)
    for reason in _OS_REASONS:
        if reason in text:
            return reason
    comments = re.findall(r" : '([^'\n]*)'", text)
    return comments[0] if comments else " ".join(text.split())[:200] or "USD could not write the layer"


def validate_usd(path: str | os.PathLike) -> list[str]:
    """Run USD's validators (UsdUtils.ComplianceChecker where this usd-core has it, else every registered
    UsdValidation validator) on a stage file; returns the error messages (warnings are not errors)."""
    path = str(path)
    try:
        from pxr.UsdUtils import ComplianceChecker
    except ImportError:
        ComplianceChecker = None
    if ComplianceChecker is not None:
        checker = ComplianceChecker(arkit=False, skipARKitRootLayerCheck=False, rootPackageOnly=False,
                                    skipVariants=False, verbose=False)
        checker.CheckCompliance(path)
        return list(checker.GetErrors()) + list(checker.GetFailedChecks())
    from pxr import UsdValidation

    stage = Usd.Stage.Open(path)
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [f"{e.GetName()}: {e.GetMessage()}" for e in errors
            if e.GetType() == UsdValidation.ValidationErrorType.Error]


# -------------------------------------------------------------------------------------------- helpers
def _splat_arrays(path: Path, splats: GaussianSplats) -> dict[str, np.ndarray]:
    """Numpy float32 arrays of the activated quantities, checked finite."""
    quats = splats.unit_quats
    arrays = {
        "positions": splats.means,
        "scales": splats.scales,
        "quats_wxyz": quats,
        "opacities": splats.opacities,
        "colors": splats.colors.clamp(0.0, 1.0),
        "sh_dc": (splats.colors - 0.5) / SH_C0,
    }
    out = {name: np.ascontiguousarray(t.detach().cpu().numpy().astype(np.float32, copy=False))
           for name, t in arrays.items()}
    for name, values in out.items():
        if not np.isfinite(values).all():
            index = int(np.flatnonzero(~np.isfinite(values).reshape(len(values), -1).all(1))[0])
            raise ExportError(f"{path}: {name} is not finite at Gaussian {index}")
    # Gf quaternions are stored imaginary-first (x, y, z, w) in memory, which is what FromNumpy reads.
    out["quats_xyzw"] = np.ascontiguousarray(out["quats_wxyz"][:, [1, 2, 3, 0]])
    if splats.labels is not None:
        out["labels"] = np.ascontiguousarray(splats.labels.detach().cpu().numpy().astype(np.int32))
    if splats.features is not None:
        out["codes"] = np.ascontiguousarray(splats.features.detach().cpu().numpy().astype(np.float32))
    return out


def _set_semantic_primvars(primvars: UsdGeom.PrimvarsAPI, arrays: dict[str, np.ndarray]) -> None:
    """Per-Gaussian class (int) and code (D floats, elementSize D) as vertex primvars, where present."""
    if "labels" in arrays:
        primvars.CreatePrimvar(SEMANTIC_PRIMVAR, Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.vertex).Set(
            Vt.IntArray.FromNumpy(arrays["labels"]))
    if "codes" in arrays:
        codes = arrays["codes"]
        primvar = primvars.CreatePrimvar(CODE_PRIMVAR, Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex,
                                         int(codes.shape[1]))
        primvar.Set(Vt.FloatArray.FromNumpy(codes.reshape(-1)))


def _extent(positions: np.ndarray, radius: np.ndarray) -> Vt.Vec3fArray:
    if len(positions) == 0:
        return Vt.Vec3fArray.FromNumpy(np.zeros((2, 3), np.float32))
    lo = (positions - radius[:, None]).min(axis=0)
    hi = (positions + radius[:, None]).max(axis=0)
    return Vt.Vec3fArray.FromNumpy(np.stack([lo, hi]).astype(np.float32))


def _define_instancer(stage: Usd.Stage, arrays: dict[str, np.ndarray], sigma_k: float) -> None:
    instancer = UsdGeom.PointInstancer.Define(stage, INSTANCER_PATH)
    UsdGeom.Scope.Define(stage, f"{INSTANCER_PATH}/Prototypes")
    sphere = UsdGeom.Sphere.Define(stage, f"{INSTANCER_PATH}/Prototypes/Sphere")
    sphere.CreateRadiusAttr(1.0)
    sphere.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(-1.0), Gf.Vec3f(1.0)]))
    instancer.CreatePrototypesRel().SetTargets([sphere.GetPath()])
    n = len(arrays["positions"])
    scales = np.float32(sigma_k) * arrays["scales"]
    instancer.CreateProtoIndicesAttr(Vt.IntArray.FromNumpy(np.zeros(n, np.int32)))
    instancer.CreatePositionsAttr(Vt.Vec3fArray.FromNumpy(arrays["positions"]))
    instancer.CreateScalesAttr(Vt.Vec3fArray.FromNumpy(scales))
    instancer.CreateOrientationsAttr(Vt.QuathArray.FromNumpy(arrays["quats_xyzw"].astype(np.float16)))
    instancer.CreateExtentAttr(_extent(arrays["positions"], scales.max(axis=1) if n else np.zeros(0, np.float32)))
    primvars = UsdGeom.PrimvarsAPI(instancer)
    # "vertex" interpolation on a PointInstancer means one value per instance.
    primvars.CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.vertex).Set(
        Vt.Vec3fArray.FromNumpy(arrays["colors"]))
    primvars.CreatePrimvar("displayOpacity", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex).Set(
        Vt.FloatArray.FromNumpy(arrays["opacities"]))
    _set_semantic_primvars(primvars, arrays)
    instancer.GetPrim().SetCustomDataByKey("sigmaK", float(sigma_k))
    instancer.GetPrim().SetDocumentation(
        f"Gaussians as spheres of radius {sigma_k:g} standard deviations (the {sigma_k:g}-sigma extent).")


def _define_splats(stage: Usd.Stage, arrays: dict[str, np.ndarray]) -> None:
    field = UsdVol.ParticleField3DGaussianSplat.Define(stage, SPLATS_PATH)
    prim = field.GetPrim()
    n = len(arrays["positions"])
    UsdVol.ParticleFieldPositionAttributeAPI(prim).CreatePositionsAttr(
        Vt.Vec3fArray.FromNumpy(arrays["positions"]))
    UsdVol.ParticleFieldOrientationAttributeAPI(prim).CreateOrientationsAttr(
        Vt.QuatfArray.FromNumpy(arrays["quats_xyzw"]))
    UsdVol.ParticleFieldScaleAttributeAPI(prim).CreateScalesAttr(Vt.Vec3fArray.FromNumpy(arrays["scales"]))
    UsdVol.ParticleFieldOpacityAttributeAPI(prim).CreateOpacitiesAttr(Vt.FloatArray.FromNumpy(arrays["opacities"]))
    sh = UsdVol.ParticleFieldSphericalHarmonicsAttributeAPI(prim)
    sh.CreateRadianceSphericalHarmonicsDegreeAttr(0)
    sh.CreateRadianceSphericalHarmonicsCoefficientsAttr(Vt.Vec3fArray.FromNumpy(arrays["sh_dc"]))
    # The schema's kernel has unit standard deviation; 3 sigma holds 99.7 % of each splat.
    field.CreateExtentAttr(_extent(arrays["positions"],
                                   3.0 * arrays["scales"].max(axis=1) if n else np.zeros(0, np.float32)))
    _set_semantic_primvars(UsdGeom.PrimvarsAPI(prim), arrays)


def _define_camera(stage: Usd.Stage, world_from_camera: np.ndarray, intrinsics: CameraIntrinsics,
                   timestamps: np.ndarray | None) -> None:
    camera = UsdGeom.Camera.Define(stage, CAMERA_PATH)
    for name, value in usd_lens(intrinsics).items():
        camera.GetPrim().GetAttribute(name).Set(float(value))
    camera.CreateProjectionAttr(UsdGeom.Tokens.perspective)
    camera.CreateClippingRangeAttr(Gf.Vec2f(0.01, 1.0e4))
    op = camera.AddTransformOp()
    # One sample per frame (a few thousand at most): this loop is over frames, not Gaussians.
    for frame, pose in enumerate(world_from_usd_camera(world_from_camera)):
        op.Set(_gf_matrix(pose), Usd.TimeCode(frame))
    stage.SetStartTimeCode(0.0)
    stage.SetEndTimeCode(float(max(len(world_from_camera) - 1, 0)))
    fps = 30.0
    if timestamps is not None and len(timestamps) > 1:
        spacing = float(np.median(np.diff(np.asarray(timestamps, dtype=np.float64))))
        if np.isfinite(spacing) and spacing > 0:
            fps = 1.0 / spacing
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)


def _gf_matrix(matrix: np.ndarray) -> Gf.Matrix4d:
    """A column-vector 4x4 as a Gf.Matrix4d, which acts on row vectors (hence the transpose)."""
    return Gf.Matrix4d(np.asarray(matrix, dtype=np.float64).T.tolist())
