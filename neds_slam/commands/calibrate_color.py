"""`neds-slam calibrate-color DATA [--frames A:B:S] [--count N] [--free-aspect]`: estimate a colour camera apart from the depth camera (a raw
Kinect v1 recording without calibration, such as 7-Scenes) from the frames, and print it as camera.yaml's
`color:` block and as a run config's `dataset.color_camera`."""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict
from pathlib import Path

import yaml

from neds_slam.commands.options import path_option  # every path option: an empty one is refused
from neds_slam import datasets
from neds_slam.commands.options import check_options
from neds_slam.commands.run import parse_frames
from neds_slam.datasets import DatasetConfig
from neds_slam.datasets.color_calibration import MIN_SIGNIFICANT_GAIN, NEAR_IDENTITY, estimate_color_camera
from neds_slam.common.value_range import AT_LEAST_ONE

def register(subparsers) -> None:
    """Add the `calibrate-color` sub-command."""
    parser = subparsers.add_parser(
        "calibrate-color", help="estimate the colour camera of an unregistered RGB-D recording",
        description="Estimate the colour camera of a recording whose colour and depth cameras differ (a raw "
                    "Kinect v1, 7-Scenes) from where the colour edges meet the depth outlines, and print it as "
                    "camera.yaml's `color:` block. See docs/datasets.md, 'Colour from a second camera'.")
    parser.add_argument("data", type=path_option, help="the dataset folder (any layout)")
    parser.add_argument("--frames", type=parse_range, default=None, metavar="A:B:S",
                        help="the part of the sequence to estimate from, start:stop:stride as in `run` (default all)")
    parser.add_argument("--count", type=int, default=40,
                        help="how many of those frames to use, spread evenly (default 40; each adds about 2 s; "
                             "docs/datasets.md says how well estimates from different frames agree)")
    parser.add_argument("--free-aspect", action="store_true",
                        help="estimate fy apart from fx (default: the colour pixels have the depth camera's aspect)")
    parser.add_argument("--type", default="auto", help="dataset layout (default auto)")
    parser.set_defaults(func=run)


def parse_range(text: str) -> tuple[int | None, int | None, int | None]:
    """--frames: 'A:B:S' as `run` takes it; a bare number is refused, since it once meant the count."""
    if ":" not in text:
        raise argparse.ArgumentTypeError(f"expected a range A:B:S (as in `neds-slam run`), got {text!r}; "
                                         "how many frames to use is --count N")
    return parse_frames(text)


def run(args: argparse.Namespace) -> int:
    """Estimate and print; returns 0, or 1 when the estimate does not improve the alignment enough."""
    check_options(args, {"--count": AT_LEAST_ONE})
    start, stop, stride = args.frames if args.frames is not None else (None, None, None)
    chosen = {key: value for key, value in (("start", start), ("stop", stop), ("stride", stride)) if value is not None}
    dataset = datasets.open(args.data, DatasetConfig(type=args.type, **chosen))
    if dataset.color_camera is not None:
        # Estimating again (new frames, a check): from the colour as it is stored, not as registered.
        print(f"# ignoring {dataset.color_camera_source}: estimating from the colour as it is stored")
        dataset.color_camera = dataset.color_camera_source = None
    start = time.perf_counter()
    result = estimate_color_camera(dataset, frames=args.count, free_aspect=args.free_aspect)
    block = {key: value for key, value in asdict(result.camera).items() if value is not None}
    block["translation_m"] = list(block["translation_m"])
    print(f"# {args.data}: {result.frames} frames, {time.perf_counter() - start:.0f} s; outline alignment "
          f"{result.identity_score:.3f} with colour as is ({result.nominal_score:.3f} within "
          f"{NEAR_IDENTITY.shift_px:g} px of it), {result.score:.3f} registered ({result.gain:.2f}x)")
    if not result.significant:
        why = (f"{result.gain:.2f}x is under {MIN_SIGNIFICANT_GAIN}x" if result.gain < MIN_SIGNIFICANT_GAIN else
               "the best camera lies at the edge of what one RGB-D device can have (no peak)")
        print(f"# no gain: {why}: the colour looks registered already (or the frames show too few outlines); "
              "registration is not advised")
        return 1
    print("# camera.yaml (own-camera layout):")
    print(yaml.safe_dump({"color": block}, sort_keys=False, default_flow_style=None).rstrip())
    print("# or, for any layout, in a run config:")
    print(yaml.safe_dump({"dataset": {"color_camera": block}}, sort_keys=False, default_flow_style=None).rstrip())
    return 0
