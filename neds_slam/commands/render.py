"""`neds-slam render RUN_DIR --trajectory est|gt|orbit --out DIR [--width --height] [--video out.mp4] [--map file.ply]`.

For each pose it writes, under DIR:
    color/NNNNNN.png     8-bit RGB (colors clamped to [0, 1])
    depth/NNNNNN.png     16-bit depth in millimetres, normalised by the silhouette (depth / alpha); 0 where
                         alpha < 0.5 (nothing there)
    semantic/NNNNNN.png  with --semantic: the rendered semantic codes decoded per pixel by the run's
                         decoder (RUN_DIR/semantics.pt), in the fixed class palette
                         (neds_slam.semantics.palette); black where alpha < 0.5. A map with per-Gaussian
                         labels and no semantics.pt: the per-pixel argmax of the composited one-hot label.
                         With features but neither, the first three principal components of the
                         composited features are shown instead, as features/NNNNNN.png.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch

from neds_slam.commands.options import path_option  # every path option: an empty one is refused
from neds_slam.commands.export import (INTRINSICS_FILE, inputs_of, load_semantics, load_splats, load_trajectory,
                                      resolve_world_up)
from neds_slam.commands.options import check_options, pick_device
from neds_slam.commands.render_folder import RenderFolder
from neds_slam.export import CameraIntrinsics, ExportError, GaussianSplats, WorldUp
from neds_slam.export.atomic import write_bytes_atomic
from neds_slam.export.run_inputs import check_semantics_match
from neds_slam.common.outputs import check_distinct, check_output_file
from neds_slam.common.poses import world_from_camera_looking_at
from neds_slam.semantics.palette import label_colors
from neds_slam.semantics.readout import classes_of_weights, one_hot_present
from neds_slam.common.value_range import AT_LEAST_ONE, IMAGE_SIDE, POSITIVE, Range, image_pixels_problem

_ALPHA_EPS = 1e-6
_SILHOUETTE = 0.5


def register(subparsers) -> None:
    """Add the `render` sub-command."""
    parser = subparsers.add_parser("render", help="render a saved map along a trajectory or an orbit",
                                   description="Render color, depth and semantic images of a saved map "
                                               "(RUN_DIR/map.pt or --map file.ply) with wsplat.")
    parser.add_argument("run_dir", type=path_option, nargs="?", help="run folder (optional with --map and --trajectory orbit)")
    parser.add_argument("--trajectory", choices=["est", "gt", "orbit"], default="est")
    parser.add_argument("--out", type=path_option, required=True, help="output folder (created)")
    parser.add_argument("--width", type=int, help="image width (default: the run's intrinsics, else 640)")
    parser.add_argument("--height", type=int, help="image height (default: the run's intrinsics, else 480)")
    parser.add_argument("--video", type=path_option, help="also write the color frames as an mp4 video")
    parser.add_argument("--fps", type=float, default=30.0, help="video frame rate")
    parser.add_argument("--semantic", action="store_true",
                        help="decode the rendered semantic codes with RUN_DIR/semantics.pt into semantic/*.png")
    parser.add_argument("--semantic-video", type=path_option, help="with --semantic: also write the decoded classes as an mp4")
    parser.add_argument("--map", type=path_option, help="render this map (.ply or .pt) instead of RUN_DIR/map.pt")
    parser.add_argument("--every", type=int, default=1, help="render every k-th pose of the trajectory")
    parser.add_argument("--orbit-frames", type=int, default=120)
    parser.add_argument("--orbit-radius", type=float, help="metres (default: median distance of the Gaussians "
                                                            "from the scene centre)")
    parser.add_argument("--orbit-elevation", type=float, default=20.0, help="degrees above the horizontal")
    parser.add_argument("--world-up", choices=["auto"] + [w.value for w in WorldUp], default="auto",
                        help="up direction of the world frame, for the orbit: auto (guessed from the run's "
                             "estimated trajectory, else -y) or an axis, written as --world-up=-y")
    parser.add_argument("--device", default=None, help="cpu or cuda[:N] (default: cuda when available)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the render in --out (or write into a non-empty folder that is not one), and "
                             "existing --video files")
    parser.set_defaults(func=run)


#: An orbit of 100,000 views is 55 minutes of video at 30 fps; 10^8 (a typo, or a test of the limits) was
#: accepted and would have taken days, its poses alone 12.8 GB. Views are written one by one, as rendered.
ORBIT_FRAMES = Range(1, 100_000)

#: The range of each numeric option. The orbit's height is radius x tan(elevation): at 90 degrees there is
#: no circle, and past 80 the cameras are over 5.7 radii up (at 89.999, 57,000), looking at a speck.
OPTION_RANGES = {"--width": IMAGE_SIDE, "--height": IMAGE_SIDE, "--fps": Range(0, 1000, open_low=True), "--every": AT_LEAST_ONE,
                 "--orbit-frames": ORBIT_FRAMES, "--orbit-radius": POSITIVE,
                 "--orbit-elevation": Range(-80, 80)}


def run(args: argparse.Namespace) -> int:
    """Render as asked; returns 0, or 2 with a message on stderr when an input or output is bad."""
    if args.run_dir is None and (args.map is None or args.trajectory != "orbit"):
        print("neds-slam: error: without RUN_DIR, give --map and --trajectory orbit", file=sys.stderr)
        return 2
    check_options(args, OPTION_RANGES)
    device = str(pick_device(args.device))  # the check run, ablate and sweep make, before anything is read
    folder = RenderFolder.claim(args.out, overwrite=args.overwrite)
    check_distinct({"--video": args.video, "--semantic-video": args.semantic_video})
    for flag, path in (("--video", args.video), ("--semantic-video", args.semantic_video)):
        if path is not None:
            check_output_file(path, flag, inputs=inputs_of(args.run_dir, args.map), overwrite=args.overwrite,
                              created=args.out)
    try:
        splats = load_splats(args.run_dir, args.map, device=device, purpose="render")
        intrinsics = load_intrinsics(args.run_dir, args.width, args.height)
        too_many = image_pixels_problem("--width x --height", intrinsics.width, intrinsics.height)
        if too_many:
            raise ExportError(too_many)
        if args.trajectory == "orbit":
            world_from_camera = orbit_poses(scene_centre(splats), args.orbit_radius or default_orbit_radius(splats),
                                            frames=args.orbit_frames, elevation_deg=args.orbit_elevation,
                                            world_up=resolve_world_up(args.world_up, args.run_dir, None))
        else:
            world_from_camera = load_trajectory(args.run_dir, args.trajectory)[1][:: args.every]
        semantics = None
        if args.semantic or args.semantic_video:
            semantics = load_semantics(args.run_dir, device)
            if semantics is None:
                where = f"{args.run_dir}/semantics.pt" if args.run_dir else "no RUN_DIR, so no semantics.pt"
                raise ExportError(f"--semantic: {where} not found (run with semantics.enabled: true)")
            check_semantics_match(semantics, splats, args.run_dir, args.map)
        made_from = {"run_dir": _text(args.run_dir), "map": _text(args.map), "trajectory": args.trajectory,
                     "views": len(world_from_camera), "width": intrinsics.width, "height": intrinsics.height}
        # Into a hidden folder beside --out: the old render is replaced only once the new one is whole.
        with folder.staged(made_from) as staging:
            written = render_sequence(splats, world_from_camera, intrinsics, staging, video=args.video,
                                      fps=args.fps, semantics=semantics, semantic_video=args.semantic_video)
    except (ExportError, FileNotFoundError) as error:
        print(f"neds-slam: error: {error}", file=sys.stderr)
        return 2
    print(f"rendered {written} views of {splats.num_gaussians} Gaussians to {args.out}"
          + (f" and {args.video}" if args.video else ""))
    return 0


def _text(path: Path | None) -> str | None:
    return None if path is None else str(path)


# ---------------------------------------------------------------------------------------------- inputs
def load_intrinsics(run_dir: Path | None, width: int | None, height: int | None) -> CameraIntrinsics:
    """The run's camera, resized to (width, height) if given; a 60-degree camera when there is no run."""
    if run_dir is not None and (run_dir / INTRINSICS_FILE).is_file():
        intrinsics = CameraIntrinsics.from_json(run_dir / INTRINSICS_FILE)
        if width or height:
            width = width or round(intrinsics.width * height / intrinsics.height)
            height = height or round(intrinsics.height * width / intrinsics.width)
            intrinsics = intrinsics.resized(width, height)
        return intrinsics
    return CameraIntrinsics.from_fov(width or 640, height or 480)


def scene_centre(splats: GaussianSplats) -> np.ndarray:
    """[3] world-frame median of the Gaussian centres (robust to stray Gaussians), metres."""
    if splats.num_gaussians == 0:
        return np.zeros(3)
    return splats.means.detach().median(dim=0).values.double().cpu().numpy()


def default_orbit_radius(splats: GaussianSplats) -> float:
    """Median distance of the Gaussians from the scene centre, metres (1 for an empty map)."""
    if splats.num_gaussians == 0:
        return 1.0
    centre = torch.as_tensor(scene_centre(splats), dtype=splats.means.dtype, device=splats.device)
    return max(float((splats.means.detach() - centre).norm(dim=1).median()), 1e-3)


def orbit_poses(centre: np.ndarray, radius: float, *, frames: int = 120, elevation_deg: float = 20.0,
                world_up: WorldUp = WorldUp.NEG_Y) -> np.ndarray:
    """Cameras on a horizontal circle around `centre`, each looking at it.

    Args:
        centre: [3] world-frame point looked at, metres.
        radius: horizontal distance of the cameras from `centre`, metres.
        frames: number of poses, evenly spaced over one turn.
        elevation_deg: height of the circle above `centre`, as an angle seen from it.
        world_up: which world direction is up.

    Returns:
        [frames, 4, 4] world_from_camera, OpenCV camera axes (x right, y down, z towards `centre`).
    """
    up = WorldUp(world_up).vector
    # Two horizontal directions spanning the plane perpendicular to `up`.
    a = np.array([1.0, 0.0, 0.0])
    b = np.cross(up, a)
    angles = np.linspace(0.0, 2.0 * np.pi, frames, endpoint=False)
    elevation = np.radians(elevation_deg)
    offsets = radius * (np.cos(angles)[:, None] * a + np.sin(angles)[:, None] * b) \
        + radius * np.tan(elevation) * up
    eyes = np.asarray(centre, np.float64) + offsets
    return world_from_camera_looking_at(eyes, np.asarray(centre, np.float64), up)


# ------------------------------------------------------------------------------------------- rendering
@dataclass(frozen=True)
class MapView:
    """One rendered view. color [H, W, 3] in [0, 1]; depth [H, W] metres (normalised, 0 where empty);
    alpha [H, W]; labels [H, W] int64 (-1 where empty) or None; features [H, W, D] or None."""

    color: torch.Tensor
    depth: torch.Tensor
    alpha: torch.Tensor
    labels: torch.Tensor | None
    features: torch.Tensor | None


def render_splats_view(splats: GaussianSplats, camera_from_world: torch.Tensor, intrinsics: CameraIntrinsics) -> MapView:
    """Render one view of the splats with wsplat.

    Isotropic splats go through `radii=`, others through `scales=` and `quats=`. Semantics: when the map has
    labels, a one-hot of the label is composited as the feature channels and the per-pixel argmax is the
    label image; otherwise the map's features (if any) are composited as they are.

    Args:
        splats: the map.
        camera_from_world: [4, 4] OpenCV camera axes, metres, on the splats' device.
        intrinsics: the pinhole camera.
    """
    import wsplat

    if camera_from_world.shape != (4, 4):
        raise ValueError(f"camera_from_world: expected shape [4, 4], got {list(camera_from_world.shape)}")
    K = torch.as_tensor(intrinsics.K, dtype=torch.float32, device=splats.device)
    if splats.is_isotropic():
        shape = {"radii": splats.log_scales[:, 0].exp()}
    else:
        shape = {"scales": splats.scales, "quats": splats.quats}
    features = None
    present = None
    if splats.labels is not None:
        # One-hot over the labels present, not over the largest id (ScanNet ids reach ~1400: a one-hot of
        # that width over a million Gaussians would not fit in memory).
        features, present = one_hot_present(splats.labels.clamp_min(0))
    elif splats.features is not None:
        features = splats.features
    with torch.no_grad():
        out = wsplat.render(splats.means, splats.opacities, splats.colors.clamp(0.0, 1.0),
                            camera_from_world.float(), K, intrinsics.width, intrinsics.height,
                            features=features, **shape)
    seen = out.alpha >= _SILHOUETTE
    depth = torch.where(seen, out.depth / out.alpha.clamp_min(_ALPHA_EPS), torch.zeros_like(out.depth))
    labels = None
    if splats.labels is not None:
        labels = torch.where(seen, classes_of_weights(out.features, present), torch.full_like(seen, -1, dtype=torch.int64))
    return MapView(out.color.clamp(0.0, 1.0), depth, out.alpha, labels,
                   out.features if splats.labels is None else None)


def render_sequence(splats: GaussianSplats, world_from_camera: np.ndarray, intrinsics: CameraIntrinsics,
                    out_dir: Path, *, video: Path | None = None, fps: float = 30.0, semantics=None,
                    semantic_video: Path | None = None) -> int:
    """Render every pose and write its images under `out_dir` (and the color frames to `video`).

    Args:
        world_from_camera: [F, 4, 4] poses, OpenCV camera axes, metres.
        semantics: a SavedSemantics that decodes the rendered codes into semantic/ (and `semantic_video`).

    Returns:
        The number of views written.
    """
    out_dir = Path(out_dir)
    decoding = semantics is not None and splats.features is not None
    if semantics is not None and not decoding:
        raise ExportError("--semantic: the map has no semantic codes to decode")
    if decoding:
        # The run's readout: composite each Gaussian's class (its labels, decoded from its code when the map
        # was loaded), or the codes themselves, decoded per pixel.
        from dataclasses import replace

        from neds_slam.configs import LabelReadout

        per_gaussian = semantics.readout is LabelReadout.GAUSSIAN_CLASSES
        splats = replace(splats, labels=semantics.decode(splats.features).to(torch.int64) if per_gaussian else None)
    for sub in ("color", "depth") + (("semantic",) if splats.labels is not None or decoding else ()) + (
            ("features",) if splats.labels is None and splats.features is not None and not decoding else ()):
        (out_dir / sub).mkdir(parents=True, exist_ok=True)
    camera_from_world = torch.linalg.inv(torch.as_tensor(np.asarray(world_from_camera), dtype=torch.float64))
    writer = VideoWriter(video, fps, intrinsics.width, intrinsics.height) if video else None
    semantic_writer = VideoWriter(semantic_video, fps, intrinsics.width, intrinsics.height) if semantic_video and decoding else None
    try:
        for index, pose in enumerate(camera_from_world):
            view = render_splats_view(splats, pose.to(device=splats.device, dtype=torch.float32), intrinsics)
            rgb = (view.color.cpu().numpy() * 255.0 + 0.5).astype(np.uint8)
            _write_png(out_dir / "color" / f"{index:06d}.png", rgb[..., ::-1])
            depth_mm = np.clip(view.depth.cpu().numpy() * 1000.0 + 0.5, 0, 65535).astype(np.uint16)
            _write_png(out_dir / "depth" / f"{index:06d}.png", depth_mm)
            if view.labels is not None and not decoding:
                _write_png(out_dir / "semantic" / f"{index:06d}.png",
                           label_palette(view.labels.cpu().numpy())[..., ::-1])
            if decoding:
                classes = (view.labels if view.labels is not None else semantics.decode(view.features)).cpu().numpy()
                classes[(view.alpha < _SILHOUETTE).cpu().numpy()] = 0
                bgr = (label_colors(classes, semantics.num_classes) * 255.0 + 0.5).astype(np.uint8)[..., ::-1]
                _write_png(out_dir / "semantic" / f"{index:06d}.png", bgr)
                if semantic_writer is not None:
                    semantic_writer.write(bgr)
            elif view.features is not None:
                _write_png(out_dir / "features" / f"{index:06d}.png",
                           feature_image(view.features, view.alpha)[..., ::-1])
            if writer is not None:
                writer.write(rgb[..., ::-1])
        for w in (writer, semantic_writer):
            if w is not None:
                w.close()
        writer = semantic_writer = None
    finally:
        for w in (writer, semantic_writer):
            if w is not None:
                w.abort()
    return len(camera_from_world)


def label_palette(labels: np.ndarray) -> np.ndarray:
    """[H, W, 3] uint8 RGB of a label image [H, W]: a fixed, well-spread colour per class; -1 is black."""
    ids = labels.astype(np.int64)
    # Golden-ratio hue steps keep neighbouring class ids far apart in colour.
    hue = ((ids * 0.6180339887) % 1.0 * 180).astype(np.uint8)
    sat = np.full_like(hue, 200)
    val = (160 + (ids % 3) * 45).astype(np.uint8)
    hsv = np.stack([hue, sat, val], axis=-1)
    rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
    rgb[ids < 0] = 0
    return rgb


def feature_image(features: torch.Tensor, alpha: torch.Tensor) -> np.ndarray:
    """[H, W, 3] uint8 RGB: the first three principal components of a feature image [H, W, D], min-max
    scaled over the pixels with alpha >= 0.5 (black elsewhere)."""
    h, w, d = features.shape
    flat = features.reshape(-1, d).double()
    seen = (alpha.reshape(-1) >= _SILHOUETTE)
    out = torch.zeros((h * w, 3), dtype=torch.float64, device=features.device)
    if int(seen.sum()) >= 2:
        x = flat[seen] - flat[seen].mean(dim=0)
        components = torch.linalg.svd(x, full_matrices=False).Vh[:3].T
        projected = x @ components
        lo, hi = projected.min(dim=0).values, projected.max(dim=0).values
        out[seen, : projected.shape[1]] = (projected - lo) / (hi - lo).clamp_min(1e-12)
    return (out.reshape(h, w, 3).cpu().numpy() * 255.0 + 0.5).astype(np.uint8)


class VideoWriter:
    """An mp4 written by OpenCV (fourcc mp4v) under a temporary name, renamed into place on `close`."""

    def __init__(self, path: Path, fps: float, width: int, height: int):
        self.path = Path(path)
        if self.path.suffix.lower() != ".mp4":
            raise ExportError(f"{self.path}: the video file name must end in .mp4")
        if not self.path.parent.is_dir():
            raise ExportError(f"{self.path}: cannot write, folder {self.path.parent} does not exist")
        self._tmp = self.path.with_name(f".{self.path.stem}.{os.getpid()}.tmp.mp4")
        self._writer = cv2.VideoWriter(str(self._tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (width, height))
        if not self._writer.isOpened():
            self.abort()
            raise ExportError(f"{self.path}: OpenCV cannot encode mp4 (codec 'mp4v' unavailable in this build); "
                              "omit --video or install an OpenCV build with FFmpeg")

    def write(self, bgr: np.ndarray) -> None:
        """Append one [H, W, 3] uint8 BGR frame."""
        self._writer.write(np.ascontiguousarray(bgr))

    def close(self) -> None:
        """Finish the file and move it into place."""
        self._writer.release()
        if not self._tmp.is_file() or self._tmp.stat().st_size == 0:
            self.abort()
            raise ExportError(f"{self.path}: OpenCV wrote no video data")
        os.replace(self._tmp, self.path)

    def abort(self) -> None:
        """Drop the partial file."""
        self._writer.release()
        self._tmp.unlink(missing_ok=True)


def _write_png(path: Path, image: np.ndarray) -> None:
    ok, encoded = cv2.imencode(".png", np.ascontiguousarray(image))
    if not ok:
        raise ExportError(f"{path}: OpenCV could not encode the PNG")
    write_bytes_atomic(path, encoded.tobytes())
