"""`neds-slam export RUN_DIR --usd OUT.usd[a|c] [--usd-mode instancer|splats|both] --ply OUT.ply`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from neds_slam.commands.options import path_option  # every path option: an empty one is refused
from neds_slam.commands.options import check_options
from neds_slam.export import CameraIntrinsics, ExportError, UsdMode, WorldUp, write_ply, write_usd
from neds_slam.export.usd import DEFAULT_SIGMA_K
from neds_slam.common.outputs import check_distinct, check_output_file
from neds_slam.run.folder import RunFolder
from neds_slam.common.value_range import Range
# Kept importable from here (the render command and older code import them from this module).
from neds_slam.export.run_inputs import (  # noqa: F401
    INTRINSICS_FILE, MAP_FILE, SEMANTICS_FILE, TRAJECTORY_FILES, load_semantics, load_splats, load_trajectory,
    resolve_world_up, with_semantic_classes)

def register(subparsers) -> None:
    """Add the `export` sub-command."""
    parser = subparsers.add_parser("export", help="export a run's map to USD and/or 3DGS PLY",
                                   description="Export a run's Gaussian map (and camera trajectory) to USD and/or "
                                               "the 3DGS PLY layout. See docs/export.md.")
    parser.add_argument("run_dir", type=path_option, help="run folder holding map.pt, intrinsics.json, trajectory_*.txt")
    parser.add_argument("--usd", type=path_option, help="write a USD stage here (.usd / .usdc binary, .usda text)")
    parser.add_argument("--usd-mode", choices=[m.value for m in UsdMode], default=UsdMode.BOTH.value,
                        help="point instancer of spheres, Gaussian splat prim, or both (default)")
    parser.add_argument("--ply", type=path_option, help="write a 3DGS PLY here")
    parser.add_argument("--map", type=path_option, help="export this map (.pt or .ply) instead of RUN_DIR/map.pt")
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
