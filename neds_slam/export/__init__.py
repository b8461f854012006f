"""Map export and import: USD (point instancer and/or Gaussian splats, plus the camera trajectory) and
the 3DGS PLY layout. See docs/export.md."""

from neds_slam.export.camera_conventions import CameraIntrinsics, usd_lens, world_from_usd_camera
from neds_slam.export.errors import ExportError, PlyError
from neds_slam.export.ply import read_ply, write_ply
from neds_slam.export.splats import GaussianSplats
from neds_slam.export.usd import UsdMode, WorldUp, validate_usd, write_usd

__all__ = ["CameraIntrinsics", "ExportError", "GaussianSplats", "PlyError", "UsdMode", "WorldUp", "read_ply",
           "usd_lens", "validate_usd", "world_from_usd_camera", "write_ply", "write_usd"]
