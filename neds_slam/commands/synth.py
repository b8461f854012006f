"""`neds-slam synth OUT_DIR`: write the built-in synthetic room (Replica layout plus labels, instance maps
and the simulated semantic features' parameters)."""

from __future__ import annotations

import argparse
import sys
import time


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `synth` sub-command."""
    parser = subparsers.add_parser("synth", help="render the built-in synthetic room to a dataset folder")
    parser.add_argument("out_dir", metavar="OUT_DIR", help="folder to write (Replica layout + semantic/, instance/, camera.yaml)")
    parser.add_argument("--frames", type=int, default=60, help="number of frames (default 60)")
    parser.add_argument("--width", type=int, default=320, help="image width in pixels (default 320)")
    parser.add_argument("--height", type=int, default=240, help="image height in pixels (default 240)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the trajectory and textures (default 0)")
    parser.add_argument("--depth-noise", type=float, default=0.0, metavar="METRES", help="std of Gaussian depth noise")
    parser.add_argument("--hole-fraction", type=float, default=0.0, help="fraction of depth pixels set invalid")
    parser.add_argument("--kinect", action="store_true",
                        help="Kinect-like artefacts: flying pixels at depth edges, holes, depth noise growing with "
                             "distance, pose jitter (a floater-prone sequence; neds_slam/datasets/sensor_noise.py)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the scene; returns the exit code."""
    from neds_slam.datasets.sensor_noise import KinectNoise
    from neds_slam.datasets.synthetic import write_synthetic_scene

    start = time.perf_counter()
    try:
        out = write_synthetic_scene(
            args.out_dir, frames=args.frames, width=args.width, height=args.height, seed=args.seed,
            depth_noise_m=args.depth_noise, hole_fraction=args.hole_fraction,
            kinect=KinectNoise() if args.kinect else None,
        )
    except ValueError as error:
        print(f"neds-slam: error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {args.frames} frames of {args.width}x{args.height} to {out} in {time.perf_counter() - start:.1f} s")
    return 0
