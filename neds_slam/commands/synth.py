"""`neds-slam synth OUT_DIR`: write the built-in synthetic room (Replica layout plus labels, instance maps
and the simulated semantic features' parameters)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from neds_slam.commands.options import path_option  # every path option: an empty one is refused


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `synth` sub-command."""
    parser = subparsers.add_parser("synth", help="render the built-in synthetic room to a dataset folder")
    parser.add_argument("out_dir", type=path_option, metavar="OUT_DIR", help="folder to write (Replica layout + semantic/, instance/, camera.yaml)")
    parser.add_argument("--frames", type=int, default=60, help="number of frames (default 60)")
    parser.add_argument("--width", type=int, default=320, help="image width in pixels (default 320)")
    parser.add_argument("--height", type=int, default=240, help="image height in pixels (default 240)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the trajectory and textures (default 0)")
    parser.add_argument("--depth-noise", type=float, default=0.0, metavar="METRES", help="std of Gaussian depth noise")
    parser.add_argument("--hole-fraction", type=float, default=0.0, help="fraction of depth pixels set invalid")
    parser.add_argument("--kinect", action="store_true",
                        help="Kinect-like artefacts: flying pixels at depth edges, holes, depth noise growing with "
                             "distance, pose jitter (a floater-prone sequence; neds_slam/datasets/sensor_noise.py)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace another scene in OUT_DIR, or write into a non-empty folder that is not one")
    parser.set_defaults(func=run)


#: The command's names of write_synthetic_scene's arguments.
FLAGS = {"frames": "--frames", "width": "--width", "height": "--height", "seed": "--seed",
         "depth_noise_m": "--depth-noise", "hole_fraction": "--hole-fraction"}


def run(args: argparse.Namespace) -> int:
    """Write the scene (whole, or not at all); returns the exit code."""
    from neds_slam.datasets.synthetic import check_scene_arguments
    from neds_slam.datasets.synthetic_folder import make_scene_folder, scene_arguments

    arguments = {"frames": args.frames, "width": args.width, "height": args.height, "seed": args.seed,
                 "depth_noise_m": args.depth_noise, "hole_fraction": args.hole_fraction}
    check_scene_arguments(FLAGS, **arguments)  # before anything is written
    start = time.perf_counter()
    out = Path(args.out_dir)
    if not make_scene_folder(out, scene_arguments(**arguments, kinect=args.kinect), overwrite=args.overwrite):
        print(f"{out}: already holds this scene ({args.frames} frames of {args.width}x{args.height}, seed "
              f"{args.seed}); nothing to do")
        return 0
    print(f"wrote {args.frames} frames of {args.width}x{args.height} to {out} in {time.perf_counter() - start:.1f} s")
    return 0
