"""Writers of small fixture folders in each dataset layout, so loader tests need no downloaded data.

Imported by the test modules beside it as tests.neds_slam.datasets.dataset_fixtures."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import yaml

from neds_slam.evaluation.trajectory_io import write_tum


def color_image(i: int, width: int, height: int) -> np.ndarray:
    """uint8 [H, W, 3] RGB, distinct per frame and pixel, so a wrong file or channel order shows."""
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    return np.stack([(10 * u + i) % 256, (7 * v + 3 * i) % 256, (u + v + 50 * i) % 256], axis=-1).astype(np.uint8)


def depth_raw(i: int, width: int, height: int) -> np.ndarray:
    """uint16 [H, W] raw depth with a few zero (invalid) pixels."""
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    raw = (1000 + 100 * i + 10 * u + v).astype(np.uint16)
    raw[0, 0] = 0
    return raw


def label_image(i: int, width: int, height: int) -> np.ndarray:
    """uint16 [H, W] class ids in 1..4."""
    u, _ = np.meshgrid(np.arange(width), np.arange(height))
    return (1 + (u + i) % 4).astype(np.uint16)


def pose(i: int) -> np.ndarray:
    """float64 [4, 4] world_from_camera: rotation of 10*i degrees about z, centre (0.1 i, 0.2, 0.3)."""
    a = np.deg2rad(10.0 * i)
    out = np.eye(4)
    out[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    out[:3, 3] = [0.1 * i, 0.2, 0.3]
    return out


def write_rgb(path: Path, rgb: np.ndarray) -> None:
    """Write an RGB uint8 image (PNG is lossless, so tests can compare exact values)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def write_gray(path: Path, image: np.ndarray) -> None:
    """Write a single-channel 8- or 16-bit image."""
    path.parent.mkdir(parents=True, exist_ok=True)
    assert cv2.imwrite(str(path), image)


def write_camera(path: Path, width: int, height: int, **changes) -> None:
    """Write camera.yaml with fx = fy = 20, centred principal point, depth_scale 1000, then `changes`
    (a value of None drops the key)."""
    data = {"fx": 20.0, "fy": 20.0, "cx": (width - 1) / 2, "cy": (height - 1) / 2, "width": width, "height": height, "depth_scale": 1000.0}
    data.update(changes)
    path.write_text(yaml.safe_dump({k: v for k, v in data.items() if v is not None}))


def make_replica(root: Path, *, frames: int = 4, width: int = 16, height: int = 12, semantics: str | None = None, camera: bool = True) -> Path:
    """A Replica-layout folder; semantics in None, "semantic_ids", "semantic_class" or "results" layout."""
    for i in range(frames):
        write_rgb(root / "results" / f"frame{i:06d}.png", color_image(i, width, height))
        write_gray(root / "results" / f"depth{i:06d}.png", depth_raw(i, width, height))
        if semantics == "semantic_ids":
            write_gray(root / "semantic_ids" / f"semantic_id_{i}.png", label_image(i, width, height))
        elif semantics == "semantic_class":
            write_gray(root / "semantic_class" / f"semantic_class_{i}.png", label_image(i, width, height))
        elif semantics == "results":
            write_gray(root / "results" / f"semantic{i:06d}.png", label_image(i, width, height))
    (root / "traj.txt").write_text("".join(" ".join(f"{v:.12f}" for v in pose(i).ravel()) + "\n" for i in range(frames)))
    if camera:
        write_camera(root / "camera.yaml", width, height, depth_scale=6553.5)
    return root


COLOR_TIMES = [10.00, 10.10, 10.20, 10.30]
# The third color frame has no depth within 0.08 s and is dropped.
DEPTH_TIMES = [10.01, 10.12, 10.31, 10.35]


def make_tum(root: Path, *, groundtruth: bool = True) -> Path:
    """A 640x480 TUM folder named like a freiburg2 sequence."""
    root.mkdir(parents=True)
    rgb_lines, depth_lines = ["# color images"], ["# depth maps"]
    for i, (tc, td) in enumerate(zip(COLOR_TIMES, DEPTH_TIMES)):
        write_rgb(root / "rgb" / f"{tc:.6f}.png", color_image(i, 640, 480))
        write_gray(root / "depth" / f"{td:.6f}.png", depth_raw(i, 640, 480))
        rgb_lines.append(f"{tc:.6f} rgb/{tc:.6f}.png")
        depth_lines.append(f"{td:.6f} depth/{td:.6f}.png")
    (root / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (root / "depth.txt").write_text("\n".join(depth_lines) + "\n")
    if groundtruth:
        # At 10.05 the camera is at the origin; at 10.15 it is at x = 0.2, turned 90 degrees about z.
        s = np.sqrt(0.5)
        (root / "groundtruth.txt").write_text(
            "# timestamp tx ty tz qx qy qz qw\n"
            "9.95 0 0 0 0 0 0 1\n10.05 0 0 0 0 0 0 1\n10.15 0.2 0 0 0 0 %.12f %.12f\n10.25 0.25 0 0 0 0 %.12f %.12f\n" % (s, s, s, s)
        )
    return root


DEPTH_K = np.array([[10.0, 0, 7.5], [0, 10.0, 5.5], [0, 0, 1]])


def write_matrix(path: Path, matrix: np.ndarray) -> None:
    """Write a whitespace-separated text matrix like ScanNet's."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(" ".join(f"{v:g}" for v in row) for row in matrix) + "\n")


def make_scannet(root: Path, frames: int = 3) -> Path:
    """A ScanNet folder: 32x24 color and labels, 16x12 depth; frame 1 lost tracking (inf pose)."""
    for i in range(frames):
        write_rgb(root / "color" / f"{i}.jpg", color_image(i, 32, 24))
        write_gray(root / "depth" / f"{i}.png", depth_raw(i, 16, 12))
        write_gray(root / "label-filt" / f"{i}.png", label_image(i, 32, 24))
        write_matrix(root / "pose" / f"{i}.txt", np.full((4, 4), -np.inf) if i == 1 else pose(i))
    K4 = np.eye(4)
    K4[:3, :3] = DEPTH_K
    write_matrix(root / "intrinsic" / "intrinsic_depth.txt", K4)
    K4c = K4.copy()
    K4c[:2] *= 2
    write_matrix(root / "intrinsic" / "intrinsic_color.txt", K4c)
    return root


NAMES = ["1700000000.000", "1700000000.500", "1700000001.000"]


def make_own(root: Path, *, groundtruth: bool = False, semantic: bool = False) -> Path:
    """An own-camera folder of 3 frames, 16x12, jpg color and png depth with the same stems."""
    for i, name in enumerate(NAMES):
        write_rgb(root / "rgb" / f"{name}.png", color_image(i, 16, 12))
        write_gray(root / "depth" / f"{name}.png", depth_raw(i, 16, 12))
        if semantic:
            write_gray(root / "semantic" / f"{name}.png", label_image(i, 16, 12))
    write_camera(root / "camera.yaml", 16, 12)
    if groundtruth:
        write_tum(root / "groundtruth.txt", np.array([5.0, 6.0, 7.0]), np.stack([pose(i) for i in range(3)]))
    return root
