"""The built-in synthetic room: procedural geometry, textures and a hand-held trajectory, ray cast in numpy.

The room is an axis-aligned box (world z up, metres) furnished with boxes, vertical cylinders and
spheres of 15 semantic classes. Colors are solid procedural textures (soft checkers, stripes, sums of
random plane waves), all band-limited to a few centimetres so a pixel of the default 320x240 camera never
sees a pattern finer than itself; the color of a pixel is the mean of a 2x2 grid of rays (supersampling,
which anti-aliases silhouettes), while its depth and class id come from the single ray through the pixel
centre, so depth is exact for the pinhole model the loaders assume. Shading is Lambertian from fixed
lights, hence view-independent, as the splatting map assumes.

`write_synthetic_scene` writes the Replica layout (results/frame*.jpg, results/depth*.png at 6553.5 units
per metre, traj.txt) plus semantic/semantic*.png, camera.yaml and classes.json, and for the simulated
semantic features (`semantics.features: sim`) instance/instance*.png (object instance ids) and
semantic_sim.json (the instances' classes and the simulation's parameters).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from neds_slam.datasets.camera import CameraIntrinsics, write_camera_yaml
from neds_slam.datasets.errors import DatasetError
from neds_slam.datasets.image_io import write_color, write_depth, write_labels
from neds_slam.datasets.sensor_noise import KinectNoise, corrupt_depth, jitter_poses
from neds_slam.common.poses import world_from_camera_looking_at
from neds_slam.common.value_range import IMAGE_SIDE, NON_NEGATIVE, SEED, Range, image_pixels_problem, out_of_range

DEPTH_SCALE = 6553.5
CLASSES = {
    0: "void", 1: "floor", 2: "wall", 3: "ceiling", 4: "rug", 5: "table", 6: "chair", 7: "sofa", 8: "cabinet",
    9: "bookshelf", 10: "lamp", 11: "bin", 12: "ball", 13: "vase", 14: "picture", 15: "door",
}
#: What `neds_slam.semantics.features.SimulatedFeatures` reads: the instances' classes and the seed.
SIM_FEATURES_FILE = "semantic_sim.json"
SIM_FEATURES_MODEL = "neds-slam simulated DINOv2-like features, v1"
ROOM_LO = (-3.0, -2.5, 0.0)
ROOM_HI = (3.0, 2.5, 2.7)
# 2x2 supersampling offsets of the color rays, in pixels from the pixel centre.
_COLOR_OFFSETS = ((-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25))
_NEAR = 1e-4


@dataclass(frozen=True)
class Box:
    """A solid axis-aligned box [lo, hi] (world metres) of one class."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    class_id: int
    #: Primitives of one object (a table's top and legs) share an id; -1 makes the primitive its own object.
    object_id: int = -1


@dataclass(frozen=True)
class Cylinder:
    """A solid vertical cylinder: centre (x, y), radius, z from z0 to z1 (world metres)."""

    x: float
    y: float
    radius: float
    z0: float
    z1: float
    class_id: int
    object_id: int = -1


@dataclass(frozen=True)
class Sphere:
    """A solid sphere: centre (world metres) and radius."""

    center: tuple[float, float, float]
    radius: float
    class_id: int
    object_id: int = -1


Primitive = Box | Cylinder | Sphere


@dataclass(frozen=True)
class Scene:
    """The furnished room and the seeded parameters of its textures.

    Attributes:
        primitives: Furniture, in any order (the room shell is implicit: ROOM_LO..ROOM_HI).
        waves: float32 [num_classes, K, 4] per class K plane waves (wave vector in rad/m, phase) whose sum
            is the smooth "noise" of that class's texture.
    """

    primitives: tuple[Primitive, ...]
    waves: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class RenderedView:
    """One rendered frame.

    Attributes:
        color: float32 [H, W, 3] RGB in [0, 1] (2x2 supersampled).
        depth: float32 [H, W] camera-z depth in metres of the ray through each pixel centre.
        labels: int64 [H, W] class ids of the same rays.
        instances: int64 [H, W] object instance ids of the same rays (see `instance_ids`).
    """

    color: np.ndarray
    depth: np.ndarray
    labels: np.ndarray
    instances: np.ndarray


def build_room(seed: int = 0) -> Scene:
    """The furnished room; the layout is fixed (the camera path is known to stay clear of it), the seed
    only varies texture details."""
    table_legs = tuple(
        Box((x - 0.03, y - 0.03, 0.0), (x + 0.03, y + 0.03, 0.70), 5, object_id=1) for x in (-0.55, 0.55) for y in (-0.35, 0.35)
    )
    primitives: tuple[Primitive, ...] = (
        Box((-1.4, -1.0, 0.0), (1.4, 1.0, 0.012), 4),  # rug
        Box((-0.6, -0.4, 0.70), (0.6, 0.4, 0.76), 5, object_id=1),  # table top
        *table_legs,
        Box((-1.1, -0.22, 0.0), (-0.7, 0.22, 0.46), 6, object_id=2),  # chair seats and backs
        Box((-1.1, -0.22, 0.46), (-1.04, 0.22, 0.95), 6, object_id=2),
        Box((0.7, -0.22, 0.0), (1.1, 0.22, 0.46), 6, object_id=3),
        Box((1.04, -0.22, 0.46), (1.1, 0.22, 0.95), 6, object_id=3),
        Box((-1.3, 2.0, 0.0), (1.3, 2.45, 0.45), 7, object_id=4),  # sofa seat and back
        Box((-1.3, 2.3, 0.45), (1.3, 2.48, 0.9), 7, object_id=4),
        Box((2.45, -1.8, 0.0), (2.95, -0.6, 1.2), 8),  # cabinet
        Box((-2.95, -1.0, 0.0), (-2.6, 1.0, 1.8), 9),  # bookshelf
        Cylinder(2.4, 1.9, 0.05, 0.0, 1.35, 10, object_id=5),  # lamp pole and shade
        Cylinder(2.4, 1.9, 0.22, 1.35, 1.65, 10, object_id=5),
        Cylinder(-2.25, -2.05, 0.18, 0.0, 0.45, 11),  # bin
        Sphere((0.25, 0.1, 0.88), 0.12, 12),  # ball on the table
        Cylinder(-0.3, -0.12, 0.07, 0.76, 0.98, 13, object_id=6),  # vase and its bulb
        Sphere((-0.3, -0.12, 1.02), 0.09, 13, object_id=6),
        Sphere((2.0, -2.0, 0.25), 0.25, 12),  # a big ball in the corner
        Box((-0.9, -2.5, 1.1), (0.9, -2.47, 2.0), 14),  # picture on the wall
        Box((2.97, 0.4, 0.0), (3.0, 1.35, 2.1), 15),  # door
    )
    rng = np.random.default_rng(seed)
    num_waves = 4
    directions = rng.normal(size=(len(CLASSES), num_waves, 3))
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    # Wavelengths of 0.15-0.6 m: visible structure, several pixels per period at the distances seen.
    wavenumbers = 2 * np.pi / rng.uniform(0.15, 0.6, size=(len(CLASSES), num_waves, 1))
    phases = rng.uniform(0, 2 * np.pi, size=(len(CLASSES), num_waves, 1))
    waves = np.concatenate([directions * wavenumbers, phases], axis=-1).astype(np.float32)
    return Scene(primitives=primitives, waves=waves)


#: Instance ids of the room shell's faces (x-lo, y-lo, z-lo = floor, x-hi, y-hi, z-hi = ceiling); 0 is none.
_SHELL_INSTANCES = 6


def instance_ids(scene: Scene) -> np.ndarray:
    """int64 [P] the object instance id of each primitive: 1-6 are the shell's faces, furniture objects
    follow in the order of their first primitive (parts with one `object_id` share an id)."""
    ids, seen = [], {}
    for index, primitive in enumerate(scene.primitives):
        key = ("object", primitive.object_id) if primitive.object_id >= 0 else ("primitive", index)
        if key not in seen:
            seen[key] = _SHELL_INSTANCES + 1 + len(seen)
        ids.append(seen[key])
    return np.array(ids, dtype=np.int64)


def instance_classes(scene: Scene) -> dict[int, int]:
    """Instance id -> class id, for the shell's faces and every furniture object."""
    shell = {1: 2, 2: 2, 3: 1, 4: 2, 5: 2, 6: 3}
    return {**shell, **{int(i): p.class_id for i, p in zip(instance_ids(scene), scene.primitives)}}


def default_intrinsics(width: int = 320, height: int = 240) -> CameraIntrinsics:
    """The synthetic camera: fx = fy = width / 2 (90 degrees horizontally, like Replica), centred."""
    f = 0.5 * width
    return CameraIntrinsics(fx=f, fy=f, cx=(width - 1) / 2, cy=(height - 1) / 2, width=width, height=height, depth_scale=DEPTH_SCALE)


# --- trajectory ---------------------------------------------------------------------------------------

#: The room's up direction (world z): it appears upwards in every synthetic image, before the roll.
Z_UP = np.array([0.0, 0.0, 1.0])

def camera_trajectory(frames: int, *, seed: int = 0, start: int = 0, stop: int | None = None) -> np.ndarray:
    """A smooth hand-held orbit around the table: ~3 cm and ~1 degree per frame.

    The camera circles the room centre (one turn per 360 frames, so long sequences stay inside the room)
    at 1.6-1.8 m, head height ~1.45 m, looking at the table, with seeded low-frequency wobble of position,
    gaze and roll like a hand-held camera.

    Args:
        frames: the trajectory's length.
        seed: seeds the wobble.
        start: the first pose wanted; `stop` one past the last (default `frames`): a part of the trajectory
            is the same bits as that part of the whole (`write_synthetic_scene` makes it part by part).

    Returns:
        float64 [stop - start, 4, 4] world_from_camera (OpenCV axes).
    """
    stop = frames if stop is None else min(stop, frames)
    rng = np.random.default_rng(seed + 7919)
    i = np.arange(start, stop, dtype=np.float64)
    angle = rng.uniform(0, 2 * np.pi) + 2 * np.pi * i / 360.0

    def wobble(amplitude: float) -> np.ndarray:
        periods = rng.uniform(40.0, 140.0, size=3)
        phases = rng.uniform(0, 2 * np.pi, size=3)
        return amplitude * np.mean([np.sin(2 * np.pi * i / p + f) for p, f in zip(periods, phases)], axis=0)

    radius_x = 1.8 + wobble(0.15)
    radius_y = 1.55 + wobble(0.12)
    eye = np.stack([radius_x * np.cos(angle), radius_y * np.sin(angle), 1.45 + wobble(0.12)], axis=-1)
    target = np.stack([wobble(0.25), wobble(0.25), 0.75 + wobble(0.15)], axis=-1)
    roll = wobble(np.deg2rad(4.0))
    # Frame by frame with a scalar roll each, as the trajectories were first made: the same bits.
    poses = [world_from_camera_looking_at(eye[k], target[k], Z_UP, roll_rad=roll[k]) for k in range(len(i))]
    return np.stack(poses) if poses else np.zeros((0, 4, 4))


#: Poses made at a time while a scene is written (a long scene never holds its whole trajectory).
TRAJECTORY_CHUNK = 1024


# --- ray casting --------------------------------------------------------------------------------------


@dataclass
class _Rays:
    """Ray directions of several sample sets per pixel, [S, H, W] per component, scaled so that the ray
    parameter t is camera-z depth; best hit so far (t, primitive index; -1 room shell, >= 0 furniture)."""

    origin: np.ndarray
    d: tuple[np.ndarray, np.ndarray, np.ndarray]
    inv: tuple[np.ndarray, np.ndarray, np.ndarray]
    t: np.ndarray
    hit: np.ndarray


def _make_rays(K: np.ndarray, world_from_camera: np.ndarray, width: int, height: int, offsets: list[tuple[float, float]]) -> _Rays:
    u = np.arange(width, dtype=np.float64)[None, None, :] + np.array([o[0] for o in offsets])[:, None, None]
    v = np.arange(height, dtype=np.float64)[None, :, None] + np.array([o[1] for o in offsets])[:, None, None]
    x = np.broadcast_to((u - K[0, 2]) / K[0, 0], (len(offsets), height, width))
    y = np.broadcast_to((v - K[1, 2]) / K[1, 1], (len(offsets), height, width))
    R = world_from_camera[:3, :3]
    d = tuple((R[k, 0] * x + R[k, 1] * y + R[k, 2]).astype(np.float32) for k in range(3))
    # A zero component would make (plane - origin) * inf a NaN; nudging it is invisible at this scale.
    d = tuple(np.where(np.abs(c) < 1e-9, np.float32(1e-9), c) for c in d)
    inv = tuple(np.float32(1.0) / c for c in d)
    shape = d[0].shape
    return _Rays(world_from_camera[:3, 3].astype(np.float32), d, inv, np.full(shape, np.inf, np.float32), np.full(shape, -1, np.int32))


def _intersect_room(rays: _Rays) -> None:
    # From inside the shell, the exit distance along each axis is to the wall the ray points at.
    exits = [np.where(rays.d[k] > 0, (ROOM_HI[k] - rays.origin[k]) * rays.inv[k], (ROOM_LO[k] - rays.origin[k]) * rays.inv[k]) for k in range(3)]
    rays.t[...] = np.minimum(np.minimum(exits[0], exits[1]), exits[2])


def _aabb(primitive: Primitive) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(primitive, Box):
        return np.array(primitive.lo), np.array(primitive.hi)
    if isinstance(primitive, Cylinder):
        r = primitive.radius
        return np.array([primitive.x - r, primitive.y - r, primitive.z0]), np.array([primitive.x + r, primitive.y + r, primitive.z1])
    c, r = np.array(primitive.center), primitive.radius
    return c - r, c + r


def _screen_window(primitive: Primitive, K: np.ndarray, camera_from_world: np.ndarray, width: int, height: int) -> tuple[slice, slice] | None:
    """Pixel rows/cols that can see the primitive, from its projected bounding box (a convex set in front
    of the camera projects inside the hull of its projected corners); None if it is off screen."""
    lo, hi = _aabb(primitive)
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    points_camera = (camera_from_world @ corners.T)[:3]
    if np.any(points_camera[2] <= 0.05):
        return slice(0, height), slice(0, width)
    u = K[0, 0] * points_camera[0] / points_camera[2] + K[0, 2]
    v = K[1, 1] * points_camera[1] / points_camera[2] + K[1, 2]
    u0, u1 = max(0, int(np.floor(u.min())) - 1), min(width, int(np.ceil(u.max())) + 2)
    v0, v1 = max(0, int(np.floor(v.min())) - 1), min(height, int(np.ceil(v.max())) + 2)
    if u0 >= u1 or v0 >= v1:
        return None
    return slice(v0, v1), slice(u0, u1)


def _hit_distance(primitive: Primitive, o: np.ndarray, d: tuple[np.ndarray, ...], inv: tuple[np.ndarray, ...]) -> np.ndarray:
    """Entry distance of each ray into the primitive (inf where it misses)."""
    if isinstance(primitive, Box):
        t_near = np.full(d[0].shape, -np.inf, np.float32)
        t_far = np.full(d[0].shape, np.inf, np.float32)
        for k in range(3):
            t1 = (primitive.lo[k] - o[k]) * inv[k]
            t2 = (primitive.hi[k] - o[k]) * inv[k]
            t_near = np.maximum(t_near, np.minimum(t1, t2))
            t_far = np.minimum(t_far, np.maximum(t1, t2))
        return np.where((t_near <= t_far) & (t_near > _NEAR), t_near, np.inf)
    if isinstance(primitive, Sphere):
        oc = o - np.array(primitive.center, np.float32)
        a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
        b = d[0] * oc[0] + d[1] * oc[1] + d[2] * oc[2]
        disc = b * b - a * (oc @ oc - primitive.radius**2)
        t = (-b - np.sqrt(np.maximum(disc, 0))) / a
        return np.where((disc >= 0) & (t > _NEAR), t, np.inf)
    return _cylinder_distance(primitive, o, d)


def _cylinder_distance(cyl: Cylinder, o: np.ndarray, d: tuple[np.ndarray, ...]) -> np.ndarray:
    ox, oy = o[0] - cyl.x, o[1] - cyl.y
    a = d[0] * d[0] + d[1] * d[1]
    b = d[0] * ox + d[1] * oy
    disc = b * b - a * (ox * ox + oy * oy - cyl.radius**2)
    t_side = (-b - np.sqrt(np.maximum(disc, 0))) / np.maximum(a, 1e-12)
    z_side = o[2] + t_side * d[2]
    t_side = np.where((disc >= 0) & (t_side > _NEAR) & (z_side >= cyl.z0) & (z_side <= cyl.z1), t_side, np.inf)
    # A ray entering through a cap: the cap plane the ray faces, hit inside the radius.
    t_cap = np.where(d[2] < 0, (cyl.z1 - o[2]) / d[2], (cyl.z0 - o[2]) / d[2])
    cap_x, cap_y = ox + t_cap * d[0], oy + t_cap * d[1]
    t_cap = np.where((t_cap > _NEAR) & (cap_x * cap_x + cap_y * cap_y <= cyl.radius**2), t_cap, np.inf)
    return np.minimum(t_side, t_cap)


def _cast(scene: Scene, rays: _Rays, K: np.ndarray, world_from_camera: np.ndarray, width: int, height: int) -> None:
    _intersect_room(rays)
    camera_from_world = np.linalg.inv(world_from_camera)
    for index, primitive in enumerate(scene.primitives):
        window = _screen_window(primitive, K, camera_from_world, width, height)
        if window is None:
            continue
        rows, cols = window
        d = tuple(c[:, rows, cols] for c in rays.d)
        inv = tuple(c[:, rows, cols] for c in rays.inv)
        t = _hit_distance(primitive, rays.origin, d, inv)
        best_t, best_hit = rays.t[:, rows, cols], rays.hit[:, rows, cols]
        closer = t < best_t
        best_t[closer] = t[closer]
        best_hit[closer] = index


# --- shading ------------------------------------------------------------------------------------------


def _room_class_and_normal(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Class ids, inward normals and instance ids (1 + face) of points on the room shell: the nearest of
    the six planes."""
    distances = np.stack([points[:, k] - ROOM_LO[k] for k in range(3)] + [ROOM_HI[k] - points[:, k] for k in range(3)], axis=1)
    face = np.argmin(np.abs(distances), axis=1)
    normals = np.zeros_like(points)
    axis = face % 3
    normals[np.arange(len(points)), axis] = np.where(face < 3, 1.0, -1.0)
    classes = np.full(len(points), 2, np.int64)
    classes[face == 2] = 1
    classes[face == 5] = 3
    return classes, normals, face.astype(np.int64) + 1


def _primitive_normal(primitive: Primitive, points: np.ndarray) -> np.ndarray:
    if isinstance(primitive, Sphere):
        n = points - np.array(primitive.center, np.float32)
        return n / np.linalg.norm(n, axis=1, keepdims=True)
    if isinstance(primitive, Cylinder):
        n = np.zeros_like(points)
        n[:, 0], n[:, 1] = points[:, 0] - primitive.x, points[:, 1] - primitive.y
        radial = np.linalg.norm(n[:, :2], axis=1)
        on_cap = np.minimum(np.abs(points[:, 2] - primitive.z0), np.abs(points[:, 2] - primitive.z1)) < np.abs(radial - primitive.radius)
        n[on_cap] = 0.0
        n[on_cap, 2] = np.where(np.abs(points[on_cap, 2] - primitive.z1) < np.abs(points[on_cap, 2] - primitive.z0), 1.0, -1.0)
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-9)
    lo, hi = np.array(primitive.lo, np.float32), np.array(primitive.hi, np.float32)
    distances = np.concatenate([np.abs(points - lo), np.abs(points - hi)], axis=1)
    face = np.argmin(distances, axis=1)
    n = np.zeros_like(points)
    n[np.arange(len(points)), face % 3] = np.where(face < 3, -1.0, 1.0)
    return n


def _noise(points: np.ndarray, waves: np.ndarray) -> np.ndarray:
    """Smooth noise in [-1, 1]: the mean of a class's plane waves at the points."""
    return np.mean(np.sin(points @ waves[:, :3].T + waves[:, 3]), axis=1)


def _soft_checker(a: np.ndarray, b: np.ndarray, size: float, c: np.ndarray | None = None) -> np.ndarray:
    """A checkerboard in [0, 1] of squares `size` metres with edges softened to ~size / 10."""
    s = np.sin(np.pi * a / size) * np.sin(np.pi * b / size)
    if c is not None:
        s = s * np.sin(np.pi * c / size + 0.5)
    return 0.5 + 0.5 * np.tanh(3.0 * s)


def _mix(t: np.ndarray, color_a: tuple[float, float, float], color_b: tuple[float, float, float]) -> np.ndarray:
    return (1 - t)[:, None] * np.array(color_a, np.float32) + t[:, None] * np.array(color_b, np.float32)


def _albedo(class_id: int, p: np.ndarray, waves: np.ndarray) -> np.ndarray:
    """The procedural texture of a class at world points p [M, 3] (solid textures: no UVs needed)."""
    n = _noise(p, waves[class_id])
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    if class_id == 1:  # floor: soft tiles
        base = _mix(_soft_checker(x, y, 0.5), (0.72, 0.66, 0.55), (0.45, 0.36, 0.27))
    elif class_id == 2:  # walls: wallpaper stripes over a vertical gradient
        stripes = 0.5 + 0.5 * np.sin(2 * np.pi * (x + y) / 0.25)
        base = _mix(0.35 * stripes + 0.3 * z / ROOM_HI[2], (0.85, 0.82, 0.72), (0.55, 0.62, 0.7))
    elif class_id == 3:  # ceiling
        base = _mix(0.5 + 0.3 * np.sin(2 * np.pi * x / 0.8), (0.93, 0.93, 0.9), (0.75, 0.77, 0.8))
    elif class_id == 4:  # rug
        base = _mix(_soft_checker(x, y, 0.25), (0.7, 0.15, 0.15), (0.15, 0.2, 0.55))
    elif class_id == 5:  # table: wood grain
        grain = 0.5 + 0.5 * np.sin(2 * np.pi * (x + 0.04 * n) / 0.08)
        base = _mix(grain, (0.55, 0.33, 0.15), (0.8, 0.58, 0.35))
    elif class_id == 6:  # chairs: 3D checker
        base = _mix(_soft_checker(x, y, 0.12, z), (0.2, 0.55, 0.25), (0.85, 0.8, 0.2))
    elif class_id == 7:  # sofa: fabric blobs
        base = _mix(0.5 + 0.5 * n, (0.15, 0.25, 0.6), (0.5, 0.65, 0.9))
    elif class_id == 8:  # cabinet: vertical stripes
        base = _mix(0.5 + 0.5 * np.sin(2 * np.pi * y / 0.15), (0.9, 0.9, 0.88), (0.35, 0.3, 0.28))
    elif class_id == 9:  # bookshelf: shelves and books
        base = _mix(_soft_checker(y, z, 0.15), (0.6, 0.2, 0.1), (0.2, 0.45, 0.6))
    elif class_id == 10:  # lamp
        base = _mix(0.5 + 0.5 * np.sin(2 * np.pi * z / 0.1), (0.95, 0.9, 0.6), (0.4, 0.35, 0.2))
    elif class_id == 11:  # bin: stripes around its axis
        base = _mix(0.5 + 0.5 * np.sin(8 * np.arctan2(y + 2.05, x + 2.25)), (0.3, 0.3, 0.3), (0.75, 0.75, 0.75))
    elif class_id == 12:  # balls: bands
        base = _mix(0.5 + 0.5 * np.sin(2 * np.pi * z / 0.08), (0.95, 0.5, 0.1), (0.95, 0.95, 0.9))
    elif class_id == 13:  # vase
        base = _mix(0.5 + 0.5 * n, (0.1, 0.5, 0.5), (0.6, 0.85, 0.8))
    elif class_id == 14:  # picture: colourful plane waves
        base = np.stack([0.5 + 0.4 * np.sin(x / 0.09), 0.5 + 0.4 * np.sin(z / 0.07 + 1.0), 0.5 + 0.4 * np.sin((x + z) / 0.11)], axis=1)
    else:  # door
        base = _mix(0.5 + 0.5 * np.sin(2 * np.pi * (y + 0.03 * n) / 0.1), (0.45, 0.28, 0.12), (0.65, 0.45, 0.25))
    return np.clip(base * (1.0 + 0.12 * n[:, None]), 0.0, 1.0).astype(np.float32)


_LIGHTS = np.array([[0.3, 0.5, 0.8], [-0.6, -0.3, 0.4]], np.float32)
_LIGHTS /= np.linalg.norm(_LIGHTS, axis=1, keepdims=True)


def _shade(normals: np.ndarray) -> np.ndarray:
    """View-independent Lambertian light factor for unit normals [M, 3]."""
    diffuse = np.maximum(normals @ _LIGHTS.T, 0.0) @ np.array([0.35, 0.2], np.float32)
    return 0.55 + diffuse


def _surface(scene: Scene, rays: _Rays) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Class ids [S, H, W], shaded colors [S, H, W, 3] and instance ids [S, H, W] at every ray's hit."""
    d = np.stack(rays.d, axis=-1).reshape(-1, 3)
    t = rays.t.reshape(-1)
    hit = rays.hit.reshape(-1)
    # One sort groups the rays by what they hit; boolean masks per primitive would rescan every ray.
    order = np.argsort(hit.astype(np.int16), kind="stable")  # int16: numpy radix-sorts it
    bounds = np.searchsorted(hit[order], np.arange(-1, len(scene.primitives) + 1))
    classes = np.empty(len(t), np.int64)
    instances = np.empty(len(t), np.int64)
    object_ids = instance_ids(scene)
    colors = np.empty((len(t), 3), np.float32)
    for index in range(-1, len(scene.primitives)):
        rays_here = order[bounds[index + 1] : bounds[index + 2]]
        if len(rays_here) == 0:
            continue
        points = rays.origin + t[rays_here, None] * d[rays_here]
        if index < 0:
            group_classes, normals, group_instances = _room_class_and_normal(points)
        else:
            group_classes = np.full(len(rays_here), scene.primitives[index].class_id, np.int64)
            group_instances = np.full(len(rays_here), object_ids[index], np.int64)
            normals = _primitive_normal(scene.primitives[index], points)
        group_colors = np.empty_like(points)
        for class_id in np.unique(group_classes):
            mask = group_classes == class_id
            group_colors[mask] = _albedo(int(class_id), points[mask], scene.waves) * _shade(normals[mask])[:, None]
        classes[rays_here] = group_classes
        instances[rays_here] = group_instances
        colors[rays_here] = group_colors
    return (classes.reshape(rays.t.shape), np.clip(colors, 0, 1).reshape(rays.t.shape + (3,)),
            instances.reshape(rays.t.shape))


def ray_cast_view(scene: Scene, K: np.ndarray, world_from_camera: np.ndarray, width: int, height: int) -> RenderedView:
    """Ray cast one view of the scene.

    Args:
        scene: The room.
        K: float [3, 3] intrinsics, pixel (u, v) centred at (u, v).
        world_from_camera: float [4, 4] camera pose (OpenCV axes).
        width: Image width in pixels; `height` likewise.

    Returns:
        Exact centre-ray depth and labels, and 2x2-supersampled color.
    """
    offsets = [(0.0, 0.0), *_COLOR_OFFSETS]
    rays = _make_rays(np.asarray(K, np.float64), np.asarray(world_from_camera, np.float64), width, height, offsets)
    _cast(scene, rays, K, world_from_camera, width, height)
    classes, colors, instances = _surface(scene, rays)
    return RenderedView(color=colors[1:].mean(axis=0).astype(np.float32), depth=rays.t[0].copy(), labels=classes[0],
                        instances=instances[0])


# --- writing ------------------------------------------------------------------------------------------


def _corrupt_depth(depth: np.ndarray, rng: np.random.Generator, depth_noise_m: float, hole_fraction: float) -> np.ndarray:
    out = depth.copy()
    if depth_noise_m > 0:
        out = out + rng.normal(0.0, depth_noise_m, size=out.shape).astype(np.float32)
    if hole_fraction > 0:
        out[rng.random(out.shape) < hole_fraction] = 0.0
    return np.maximum(out, 0.0)


#: The most frames a synthetic scene has: an hour at 30 fps, about 100000 files (a `--frames 100000000`
#: would have run for months and, as it was, allocated its 13 GB trajectory first).
MAX_FRAMES = 100_000
#: The range of each numeric argument of `write_synthetic_scene` (the synth command and sweep specs name
#: them their own way: `--depth-noise`, `synthetic.depth_noise_m`). A NaN depth noise added no noise.
SCENE_ARGUMENT_RANGES = {"frames": Range(1, MAX_FRAMES), "width": Range(8, IMAGE_SIDE.high), "height": Range(8, IMAGE_SIDE.high),
                         "seed": SEED, "depth_noise_m": NON_NEGATIVE, "hole_fraction": Range(0, 1, open_high=True)}


def check_scene_arguments(names: dict[str, str] | None = None, **values: float) -> None:
    """Raise DatasetError for the first of `values` (keyword = argument of `write_synthetic_scene`) outside
    `SCENE_ARGUMENT_RANGES`, naming it as `names` does (default: the argument's own name)."""
    for name, value in values.items():
        problem = out_of_range((names or {}).get(name, name), value, SCENE_ARGUMENT_RANGES[name])
        if problem:
            raise DatasetError(None, problem)
    if "width" in values and "height" in values:
        named = {key: (names or {}).get(key, key) for key in ("width", "height")}
        problem = image_pixels_problem(f"{named['width']} x {named['height']}", values["width"], values["height"])
        if problem:
            raise DatasetError(None, problem)


def write_synthetic_scene(
    out_dir: str | Path,
    *,
    frames: int = 60,
    width: int = 320,
    height: int = 240,
    seed: int = 0,
    depth_noise_m: float = 0.0,
    hole_fraction: float = 0.0,
    kinect: KinectNoise | None = None,
) -> Path:
    """Render the room along its trajectory and write it in the Replica layout (see the module docstring).

    Args:
        out_dir: Folder to write (created; existing frame files are overwritten: see
            `neds_slam.datasets.synthetic_folder` for a folder written whole or not at all).
        frames: Number of frames.
        width: Image width in pixels; `height` likewise.
        seed: Seeds the trajectory wobble, texture details and depth corruption.
        depth_noise_m: Standard deviation in metres of Gaussian noise added to the stored depth.
        hole_fraction: Fraction of depth pixels set to 0 (invalid), chosen at random.
        kinect: Kinect-like artefacts (flying pixels, holes, distance-dependent noise, pose jitter;
            neds_slam.datasets.sensor_noise), applied before `depth_noise_m` and `hole_fraction`; None
            for a perfect sensor. The trajectory written is the jittered one (the true camera path).

    Returns:
        The scene folder.
    """
    check_scene_arguments(frames=frames, width=width, height=height, seed=seed, depth_noise_m=depth_noise_m,
                          hole_fraction=hole_fraction)
    out = Path(out_dir)
    (out / "results").mkdir(parents=True, exist_ok=True)
    (out / "semantic").mkdir(exist_ok=True)
    (out / "instance").mkdir(exist_ok=True)
    scene = build_room(seed)
    camera = default_intrinsics(width, height)
    rng = np.random.default_rng(seed + 104729)
    # Its own stream, so that a scene without the artefacts draws exactly what it drew before them.
    sensor_rng = np.random.default_rng(seed + 15485863)
    with open(out / "traj.txt", "w", encoding="utf-8") as trajectory:
        # Part by part, each frame written as it is made: memory does not grow with the frame count.
        for first in range(0, frames, TRAJECTORY_CHUNK):
            poses = camera_trajectory(frames, seed=seed, start=first, stop=first + TRAJECTORY_CHUNK)
            if kinect is not None:
                poses = jitter_poses(poses, kinect, sensor_rng)
            for i, world_from_camera in enumerate(poses, start=first):
                view = ray_cast_view(scene, camera.K, world_from_camera, width, height)
                depth = view.depth if kinect is None else corrupt_depth(view.depth, kinect, sensor_rng)
                write_color(out / "results" / f"frame{i:06d}.jpg", view.color, jpeg_quality=98)
                write_depth(out / "results" / f"depth{i:06d}.png",
                            _corrupt_depth(depth, rng, depth_noise_m, hole_fraction), DEPTH_SCALE)
                write_labels(out / "semantic" / f"semantic{i:06d}.png", view.labels)
                write_labels(out / "instance" / f"instance{i:06d}.png", view.instances)
            np.savetxt(trajectory, poses.reshape(len(poses), 16), fmt="%.12f")
    sim = {"model": SIM_FEATURES_MODEL, "seed": seed,
           "instance_classes": {str(k): v for k, v in instance_classes(scene).items()}}
    (out / SIM_FEATURES_FILE).write_text(json.dumps(sim, indent=1))
    write_camera_yaml(out / "camera.yaml", camera)
    (out / "classes.json").write_text(json.dumps({str(k): v for k, v in CLASSES.items()}, indent=1))
    return out
