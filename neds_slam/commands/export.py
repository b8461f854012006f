"""`neds-slam export RUN_DIR --usd OUT.usd[a|c] [--usd-mode instancer|splats|both] --ply OUT.ply`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from neds_slam.commands.options import check_options
from neds_slam.errors import brief
from neds_slam.export import (CameraIntrinsics, ExportError, GaussianSplats, UsdMode, WorldUp, read_ply, write_ply,
                              write_usd)
from neds_slam.export.usd import DEFAULT_SIGMA_K
from neds_slam.outputs import check_distinct, check_output_file
from neds_slam.run_folder import RunFolder, torch_load_problem
from neds_slam.value_range import Range

MAP_FILE = "map.pt"
SEMANTICS_FILE = "semantics.pt"
INTRINSICS_FILE = "intrinsics.json"
TRAJECTORY_FILES = {"est": "trajectory_est.txt", "gt": "trajectory_gt.txt"}


def register(subparsers) -> None:
    """Add the `export` sub-command."""
    parser = subparsers.add_parser("export", help="export a run's map to USD and/or 3DGS PLY",
                                   description="Export a run's Gaussian map (and camera trajectory) to USD and/or "
                                               "the 3DGS PLY layout. See docs/export.md.")
    parser.add_argument("run_dir", type=Path, help="run folder holding map.pt, intrinsics.json, trajectory_*.txt")
    parser.add_argument("--usd", type=Path, help="write a USD stage here (.usd / .usdc binary, .usda text)")
    parser.add_argument("--usd-mode", choices=[m.value for m in UsdMode], default=UsdMode.BOTH.value,
                        help="point instancer of spheres, Gaussian splat prim, or both (default)")
    parser.add_argument("--ply", type=Path, help="write a 3DGS PLY here")
    parser.add_argument("--map", type=Path, help="export this map (.pt or .ply) instead of RUN_DIR/map.pt")
    parser.add_argument("--trajectory", choices=["est", "gt", "none"], default="est",
                        help="which camera trajectory the USD stage animates (default est)")
    parser.add_argument("--world-up", choices=["auto"] + [w.value for w in WorldUp], default="auto",
                        help="up direction of the map's world frame: auto (guessed from the camera trajectory, "
                             "else -y) or an axis, written as --world-up=-y")
    parser.add_argument("--sigma-k", type=float, default=DEFAULT_SIGMA_K,
                        help="instancer sphere radius in standard deviations (default %(default)s)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace existing --usd / --ply files (never the run's own files, nor the map read)")
    parser.set_defaults(func=run)


def inputs_of(run_dir: Path | None, map_path: Path | None) -> list[Path]:
    """The files an export or render must not write over: every file of the run folder and the map read."""
    files = list(RunFolder(run_dir).output_files()) if run_dir is not None else []
    return files + ([Path(map_path)] if map_path is not None else [])


def run(args: argparse.Namespace) -> int:
    """Export as asked; returns 0, or 2 with a message on stderr when an input or output is bad."""
    if args.usd is None and args.ply is None:
        print("neds-slam: error: nothing to do; give --usd and/or --ply", file=sys.stderr)
        return 2
    check_options(args, {"--sigma-k": SIGMA_K_RANGE})
    check_distinct({"--usd": args.usd, "--ply": args.ply})
    for flag, path in (("--ply", args.ply), ("--usd", args.usd)):
        if path is not None:
            check_output_file(path, flag, inputs=inputs_of(args.run_dir, args.map), overwrite=args.overwrite)
    try:
        splats = with_semantic_classes(load_splats(args.run_dir, args.map), args.run_dir)
        if args.ply is not None:
            write_ply(splats, args.ply)
            print(f"wrote {args.ply} ({splats.num_gaussians} Gaussians)")
        if args.usd is not None:
            trajectory = timestamps = intrinsics = None
            if args.trajectory != "none":
                timestamps, trajectory = load_trajectory(args.run_dir, args.trajectory)
                intrinsics = CameraIntrinsics.from_json(args.run_dir / INTRINSICS_FILE)
            write_usd(splats, args.usd, trajectory=trajectory, intrinsics=intrinsics, timestamps=timestamps,
                      mode=UsdMode(args.usd_mode), world_up=resolve_world_up(args.world_up, args.run_dir, trajectory),
                      sigma_k=args.sigma_k)
            frames = 0 if trajectory is None else len(trajectory)
            print(f"wrote {args.usd} ({splats.num_gaussians} Gaussians, {args.usd_mode}, {frames} camera frames)")
    except (ExportError, FileNotFoundError) as error:
        print(f"neds-slam: error: {error}", file=sys.stderr)
        return 2
    return 0


SIGMA_K_RANGE = Range(0, 100, open_low=True)
"""Instancer radii in standard deviations: beyond a hundred the scales (float32 in USD) say nothing more,
and at 1e308 they overflowed to inf and were written as such."""


def load_splats(run_dir: Path | None, map_path: Path | None, device: str = "cpu") -> GaussianSplats:
    """The map to export or render: `map_path` (.ply read as splats, anything else as a GaussianMap
    checkpoint) when given, else RUN_DIR/map.pt."""
    if map_path is None:
        if run_dir is None:
            raise ExportError("no map: give RUN_DIR or --map")
        if Path(run_dir).is_file():
            raise ExportError(f"{run_dir}: is a file, not a run folder; give a run folder, or the map with --map")
        map_path = run_dir / MAP_FILE
    map_path = Path(map_path)
    if map_path.suffix.lower() == ".ply":
        return read_ply(map_path, device=device)  # refuses non-finite values itself
    if not map_path.is_file():
        raise ExportError(f"{map_path}: no such map file")
    from neds_slam.gaussian_map import GaussianMap

    try:
        state = torch.load(map_path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch.load raises many kinds; name the file either way
        raise ExportError(f"{map_path}: cannot load the map: {torch_load_problem(error)}") from None
    try:
        splats = GaussianSplats.from_map(GaussianMap.from_state_dict(state, device))
    except AttributeError:  # not even a mapping of tensors (a list, a number): nothing to name
        raise ExportError(f"{map_path}: not a map neds-slam wrote (expected its dict of tensors)") from None
    except (KeyError, ValueError, TypeError) as error:
        raise ExportError(f"{map_path}: not a map neds-slam wrote ({brief(error)})") from None
    bad = splats.first_non_finite()
    if bad is not None:  # the same refusal for export and render: a NaN Gaussian renders black, silently
        raise ExportError(f"{map_path}: {bad[0]} is not finite at Gaussian {bad[1]} of {splats.num_gaussians}; "
                          "the map is damaged (a diverged run?)")
    return splats


def load_semantics(run_dir: Path | None, device: str = "cpu"):
    """RUN_DIR/semantics.pt (the decoder and class names) as a SavedSemantics, or None without one."""
    if run_dir is None or not (Path(run_dir) / SEMANTICS_FILE).is_file():
        return None
    from neds_slam.semantics.fusion import SavedSemantics

    path = Path(run_dir) / SEMANTICS_FILE
    try:
        return SavedSemantics.load(path, device)
    except Exception as error:  # torch.load raises many kinds; name the file either way
        raise ExportError(f"{path}: cannot load the semantics: {torch_load_problem(error)}") from None


def with_semantic_classes(splats: GaussianSplats, run_dir: Path | None) -> GaussianSplats:
    """The splats with each Gaussian's class (its code decoded by the run's decoder) as `labels`, when the
    run has semantics.pt and the map carries its codes; the splats as they are otherwise."""
    saved = load_semantics(run_dir, str(splats.device))
    if saved is None or splats.features is None:  # the decoder's classes win over labels kept per Gaussian
        return splats
    if splats.features.shape[1] != saved.gaussian_dim:
        raise ExportError(f"{Path(run_dir) / SEMANTICS_FILE}: decodes {saved.gaussian_dim}-d codes, the map has "
                          f"{splats.features.shape[1]} feature channels")
    from dataclasses import replace

    return replace(splats, labels=saved.decode(splats.features).to(torch.int64))


def resolve_world_up(choice: str, run_dir: Path | None, trajectory: np.ndarray | None) -> WorldUp:
    """`choice` as a WorldUp; "auto" guesses it from `trajectory`, else from RUN_DIR's estimated trajectory,
    else takes -y (an OpenCV-style world such as the first camera's frame)."""
    if choice != "auto":
        return WorldUp(choice)
    if trajectory is None and run_dir is not None and (run_dir / TRAJECTORY_FILES["est"]).is_file():
        trajectory = load_trajectory(run_dir, "est")[1]
    if trajectory is None or len(trajectory) == 0:
        return WorldUp.NEG_Y
    return WorldUp.from_trajectory(trajectory)


def load_trajectory(run_dir: Path, which: str) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps [F] s, world_from_camera [F, 4, 4] OpenCV axes) of RUN_DIR's `est` or `gt` trajectory."""
    from neds_slam.evaluation.trajectory_io import read_tum

    path = run_dir / TRAJECTORY_FILES[which]
    if not path.is_file():
        raise ExportError(f"{path}: no such trajectory file")
    try:
        timestamps, world_from_camera = read_tum(path)
    except ValueError as error:  # a DatasetError names the file itself
        raise ExportError(f"{path}: {getattr(error, 'problem', error)}") from None
    return np.asarray(timestamps, np.float64), np.asarray(world_from_camera, np.float64)
