"""A saved map in the viewer: a run folder (map, trajectories, intrinsics, semantics) or a 3DGS PLY file.

The colourings offered: the map's colours; depth in the first keyframe's camera; decoded classes (with the
class names as a legend) when the run has semantics; and the Gaussians VCVP would mark as outliers from the
keyframes (each keyframe checked against its four virtual cameras, with the map's own rendered depth for
the focal point, since a run folder keeps no sensor images).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

import wsplat
from neds_slam.configs import ViewPruningConfig, ViewPruningMethod
from neds_slam.export.errors import ExportError
from neds_slam.export.splats import GaussianSplats
from neds_slam.slam.view import View
from neds_slam.common.safe_yaml import load_yaml
from neds_slam.common.text_files import read_text
from neds_slam.slam.map.view_pruning import ViewConsistency
from neds_slam.viewer.scene import (UP_VECTORS, CameraPose, camera_pose, class_colors, class_legend, depth_colors,
                                   overview_camera, splat_arrays)
from neds_slam.common.text_files import parse_json

#: A browser draws this many splats smoothly on a laptop GPU; larger maps show a seeded subset.
DEFAULT_MAX_SPLATS = 300_000


@dataclass(frozen=True)
class SavedScene:
    """Everything the viewer shows of a saved map; `world_up` is its world's up axis ('+z', '-y', ...)."""

    splats: GaussianSplats
    colorings: dict[str, np.ndarray]
    legend: str
    estimated_centres: np.ndarray | None
    gt_centres: np.ndarray | None
    keyframes: list[CameraPose]
    world_up: str = "-y"


def load_saved_scene(path: Path) -> SavedScene:
    """A run folder (its map.pt, trajectories, intrinsics.json, config.yaml and semantics.pt) or a .ply map.

    Raises:
        ExportError: naming the file that is missing or unreadable.
    """
    from neds_slam.export.run_inputs import load_splats, load_semantics, load_trajectory, with_semantic_classes

    path = Path(path)
    run_dir = path if path.is_dir() else None
    if run_dir is None and not path.is_file():
        raise ExportError(f"{path}: no such run folder or map file")
    splats = load_splats(run_dir, None if run_dir else path, purpose="show")
    colorings: dict[str, np.ndarray] = {}
    legend = ""
    estimated = gt = None
    keyframes: list[CameraPose] = []
    if run_dir is not None:
        splats = with_semantic_classes(splats, run_dir)
        saved = load_semantics(run_dir)
        if splats.labels is not None:
            labels = splats.labels.cpu().numpy()
            count = saved.num_classes if saved is not None else int(labels.max(initial=0)) + 1
            colorings["classes"] = class_colors(labels, count)
            legend = class_legend(saved.class_names if saved is not None else {}, np.unique(labels), count)
        poses = {}
        for name in ("est", "gt"):
            try:
                poses[name] = load_trajectory(run_dir, name)[1]
            except ExportError:
                poses[name] = None
        estimated = None if poses["est"] is None else poses["est"][:, :3, 3]
        gt = None if poses["gt"] is None else poses["gt"][:, :3, 3]
        intrinsics_path = run_dir / "intrinsics.json"
        if poses["est"] is not None and intrinsics_path.is_file():
            keyframes, K, width, height = _keyframe_cameras(run_dir, intrinsics_path, poses["est"])
            colorings["depth"] = depth_colors(splats.means.cpu().numpy(), np.linalg.inv(_pose_of(keyframes[0])))
            colorings["VCVP outliers"] = lambda: _outlier_colors(splats, keyframes, K, width, height)
    from neds_slam.export.run_inputs import resolve_world_up

    world_up = resolve_world_up("auto", run_dir, None).value
    return SavedScene(splats, colorings, legend, estimated, gt, keyframes, world_up)


def _keyframe_cameras(run_dir: Path, intrinsics_path: Path, estimated: np.ndarray):
    """The keyframes' cameras: every `keyframes.every`-th estimated pose (the run's rule), K and size."""
    try:
        intrinsics = parse_json(read_text(intrinsics_path))
        K = np.array([[intrinsics["fx"], 0.0, intrinsics["cx"]], [0.0, intrinsics["fy"], intrinsics["cy"]],
                      [0.0, 0.0, 1.0]])
        width, height = int(intrinsics["width"]), int(intrinsics["height"])
    except (ValueError, KeyError, TypeError) as error:
        raise ExportError(f"{intrinsics_path}: unreadable intrinsics ({error})") from None
    every = _keyframe_every(run_dir / "config.yaml")
    cameras = [camera_pose(pose, K, width, height) for pose in estimated[::every]]
    return cameras, K, width, height


def _keyframe_every(config_path: Path) -> int:
    import yaml

    try:
        tree = load_yaml(read_text(config_path)) if config_path.is_file() else {}
        return max(1, int(tree.get("keyframes", {}).get("every", 5)))
    except (yaml.YAMLError, AttributeError, TypeError, ValueError):  # TextFileError is a ValueError
        return 5


def _pose_of(camera: CameraPose) -> np.ndarray:
    """world_from_camera [4, 4] of a CameraPose."""
    from neds_slam.common.poses import quat_to_rotmat

    pose = np.eye(4)
    pose[:3, :3] = quat_to_rotmat(torch.as_tensor(camera.wxyz, dtype=torch.float64)).numpy()
    pose[:3, 3] = camera.position
    return pose


#: Keyframes the outlier colouring checks (evenly spread over the run) and how many go into one
#: visibility pass: its cost stays bounded on long runs with large maps.
OUTLIER_KEYFRAMES, OUTLIER_BATCH = 64, 8


def _outlier_colors(splats: GaussianSplats, keyframes: list[CameraPose], K: np.ndarray, width: int,
                    height: int) -> np.ndarray:
    """[N, 3]: red where VCVP (configuration C, 10 degrees) marks a Gaussian from any of up to
    OUTLIER_KEYFRAMES keyframes, grey elsewhere (computed on the GPU when there is one)."""
    device = "cuda" if torch.cuda.is_available() else "cpu"
    gmap = splats.to_map(device)
    K_t = torch.as_tensor(K, dtype=torch.float32, device=device)
    picks = np.unique(np.linspace(0, len(keyframes) - 1, min(len(keyframes), OUTLIER_KEYFRAMES)).round().astype(int))
    check = ViewConsistency(ViewPruningConfig(method=ViewPruningMethod.VCVP, keyframes=OUTLIER_BATCH))
    g = gmap.render_tensors()
    outliers = torch.zeros(gmap.num_gaussians, dtype=torch.bool, device=device)
    for start in range(0, len(picks), OUTLIER_BATCH):
        views = []
        for i in picks[start:start + OUTLIER_BATCH]:
            camera_from_world = torch.as_tensor(np.linalg.inv(_pose_of(keyframes[i])), dtype=torch.float32, device=device)
            with torch.no_grad():
                out = wsplat.render(g.means, g.opacities, g.colors, camera_from_world, K_t, width, height, radii=g.radii)
            # The map's own depth stands in for the sensor's (a run folder keeps no images).
            depth = torch.where(out.alpha > 0.5, out.depth / out.alpha.clamp_min(1e-6), torch.zeros_like(out.depth))
            views.append(View(frame_index=int(i), color=out.color, depth=depth, camera_from_world=camera_from_world))
        outliers |= check.virtual_view_outliers(gmap, views, K_t, width, height)
    colors = np.full((splats.num_gaussians, 3), 0.6, dtype=np.float32)
    colors[outliers.cpu().numpy()] = (0.95, 0.1, 0.1)
    return colors


def show_saved_scene(viewer, scene: SavedScene, *, max_splats: int = DEFAULT_MAX_SPLATS) -> None:
    """Put a SavedScene on a MapViewer."""
    def make(rgbs):
        return splat_arrays(scene.splats, max_count=max_splats, rgbs=rgbs)[0]

    viewer.set_splats(make, scene.colorings)
    up = UP_VECTORS[scene.world_up]
    position, look_at = overview_camera(scene.splats.means.cpu().numpy(), up)
    viewer.set_view(scene.world_up, position, look_at)
    viewer.set_legend(scene.legend)
    if scene.gt_centres is not None:
        viewer.set_trajectory("ground_truth", scene.gt_centres, (60, 60, 60))
    if scene.estimated_centres is not None:
        viewer.set_trajectory("estimate", scene.estimated_centres, (230, 60, 40))
    viewer.set_keyframes(scene.keyframes)
    viewer.set_stats({"Gaussians": f"{scene.splats.num_gaussians:,}", "keyframes": str(len(scene.keyframes))})
