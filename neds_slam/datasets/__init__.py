"""RGB-D datasets: one Frame type and one lazy dataset interface for every layout.

`open(path)` recognises Replica (NICE-SLAM layout), TUM RGB-D, ScanNet, a user's own camera folder and
the built-in synthetic room; `DatasetConfig.type` forces one. See docs/datasets.md.
"""

from __future__ import annotations

from pathlib import Path

from neds_slam.datasets.base import Frame, RGBDDataset
from neds_slam.datasets.camera import CameraIntrinsics, read_camera_yaml
from neds_slam.datasets.config import DatasetConfig
from neds_slam.datasets.errors import DatasetError, DatasetFileNotFoundError
from neds_slam.datasets.own_camera import OwnCameraDataset
from neds_slam.datasets.replica import ReplicaDataset, SyntheticDataset
from neds_slam.datasets.scannet import ScanNetDataset
from neds_slam.datasets.tum import TumDataset

__all__ = [
    "CameraIntrinsics",
    "DatasetConfig",
    "DatasetError",
    "DatasetFileNotFoundError",
    "Frame",
    "OwnCameraDataset",
    "RGBDDataset",
    "ReplicaDataset",
    "ScanNetDataset",
    "SyntheticDataset",
    "TumDataset",
    "detect_layout",
    "open",
    "read_camera_yaml",
]

LOADERS: dict[str, type[RGBDDataset]] = {
    "replica": ReplicaDataset,
    "synthetic": SyntheticDataset,
    "tum": TumDataset,
    "scannet": ScanNetDataset,
    "own": OwnCameraDataset,
}


def detect_layout(path: str | Path) -> str:
    """Which layout a dataset folder has, from the files that mark each one.

    Args:
        path: The dataset folder.

    Returns:
        One of "synthetic", "replica", "tum", "scannet", "own".
    """
    root = Path(path)
    if not root.is_dir():
        raise DatasetFileNotFoundError(root, "dataset folder not found")
    if (root / "results").is_dir():
        is_synthetic = (root / "camera.yaml").is_file() and (root / "classes.json").is_file()
        return "synthetic" if is_synthetic else "replica"
    if (root / "rgb.txt").is_file() and (root / "depth.txt").is_file():
        return "tum"
    if (root / "color").is_dir() and (root / "depth").is_dir() and (root / "pose").is_dir():
        return "scannet"
    if (root / "rgb").is_dir() and (root / "depth").is_dir():
        return "own"
    raise DatasetError(
        root,
        "unrecognised dataset layout: expected results/ (Replica), rgb.txt + depth.txt (TUM), color/ + depth/ + pose/"
        " (ScanNet) or rgb/ + depth/ + camera.yaml (own camera)",
    )


def open(path: str | Path, config: DatasetConfig | None = None) -> RGBDDataset:  # noqa: A001 - the package's verb
    """Open an RGB-D sequence folder lazily, checking its layout (cheap checks) now.

    Args:
        path: The dataset folder.
        config: Range, stride, downscale and overrides; `config.type` forces a layout ("auto" detects it).

    Returns:
        The dataset; frames are read (and checked) when indexed.
    """
    config = config or DatasetConfig()
    root = Path(path)
    layout = detect_layout(root) if config.type == "auto" else config.type
    if not root.is_dir():
        raise DatasetFileNotFoundError(root, "dataset folder not found")
    return LOADERS[layout](root, config)
