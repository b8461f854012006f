"""A scene seen by a depth camera and by a separate colour camera (a Kinect v1's two cameras): textured
boxes in front of a textured wall, ray-cast exactly for each camera, so registration and the colour
camera's estimate have a ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from neds_slam.datasets.registration import ColorCameraConfig

WIDTH, HEIGHT = 160, 120
#: The depth camera's intrinsics (the SLAM's camera).
DEPTH_K = np.array([[150.0, 0.0, 79.5], [0.0, 150.0, 59.5], [0.0, 0.0, 1.0]])
#: The colour camera: a shorter focal length (a wider view, as on a Kinect v1), its principal point off
#: centre, 2.5 cm to the side.
COLOR_CAMERA = ColorCameraConfig(fx=135.0, fy=136.0, cx=81.0, cy=58.0, translation_m=(-0.025, 0.0, 0.0))
WALL_DEPTH_M = 3.0


@dataclass(frozen=True)
class Box:
    """A fronto-parallel rectangle at depth z (metres), x in [x0, x1], y in [y0, y1] (depth camera frame)."""

    z: float
    x0: float
    x1: float
    y0: float
    y1: float
    hue: tuple[float, float, float]


def boxes_for(frame: int) -> list[Box]:
    """A few boxes at different depths whose places change with the frame."""
    rng = np.random.default_rng(frame)
    boxes = []
    for k in range(4):
        z = float(rng.uniform(0.9, 2.4))
        cx, cy = rng.uniform(-0.5, 0.5) * z, rng.uniform(-0.35, 0.35) * z
        half = rng.uniform(0.08, 0.2) * z
        boxes.append(Box(z, cx - half, cx + half, cy - half * 0.8, cy + half * 0.8, tuple(rng.uniform(0.1, 0.9, 3))))
    return boxes


def _texture(points: np.ndarray, hue: tuple[float, float, float]) -> np.ndarray:
    x, y = points[..., 0], points[..., 1]
    pattern = 0.12 * np.sin(25.0 * x) * np.cos(19.0 * y)
    return np.clip(np.asarray(hue) + pattern[..., None], 0.0, 1.0)


def ray_cast(boxes: list[Box], K: np.ndarray, centre: np.ndarray, width: int = WIDTH,
             height: int = HEIGHT) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(colour float32 [H, W, 3], depth along the camera's z float32 [H, W], surface id int64 [H, W]: 0 the
    wall, k the k-th box) of a camera at `centre` (depth camera frame, same orientation) with intrinsics K."""
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    directions = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    depth = np.full((height, width), WALL_DEPTH_M - centre[2])
    color = _texture(centre + depth[..., None] * directions, (0.5, 0.55, 0.6))
    ids = np.zeros((height, width), dtype=np.int64)
    order = sorted(range(len(boxes)), key=lambda k: -boxes[k].z)  # far to near: nearer boxes overwrite
    for k in order:
        box = boxes[k]
        distance = box.z - centre[2]
        points = centre + distance * directions
        inside = (points[..., 0] >= box.x0) & (points[..., 0] <= box.x1) & (points[..., 1] >= box.y0) & (points[..., 1] <= box.y1)
        depth = np.where(inside, distance, depth)
        color = np.where(inside[..., None], _texture(points, box.hue), color)
        ids = np.where(inside, k + 1, ids)
    return color.astype(np.float32), depth.astype(np.float32), ids


def frame_pair(frame: int, color_camera: ColorCameraConfig = COLOR_CAMERA) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(colour camera's image, depth camera's depth, the colour the depth camera would have seen)."""
    color, depth, truth_color, _, _ = frame_with_ids(frame, color_camera)
    return color, depth, truth_color


def frame_with_ids(frame: int, color_camera: ColorCameraConfig = COLOR_CAMERA):
    """frame_pair's three images, then the surface ids seen by the colour camera and by the depth camera."""
    boxes = boxes_for(frame)
    truth_color, depth, truth_ids = ray_cast(boxes, DEPTH_K, np.zeros(3))
    colour_centre = -np.asarray(color_camera.translation_m)  # colour_from_depth: X_c = X + t
    width, height = color_camera.size((WIDTH, HEIGHT))
    color, _, ids = ray_cast(boxes, color_camera.K, colour_centre, width, height)
    return color, depth, truth_color, ids, truth_ids
