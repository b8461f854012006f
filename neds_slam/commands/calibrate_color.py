"""`neds-slam calibrate-color DATA [--frames N]`: estimate a colour camera apart from the depth camera (a raw
Kinect v1 recording without calibration, such as 7-Scenes) from the frames, and print it as camera.yaml's
`color:` block and as a run config's `dataset.color_camera`."""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict
from pathlib import Path

import yaml

from neds_slam import datasets
from neds_slam.commands.options import check_options
from neds_slam.datasets import DatasetConfig
from neds_slam.datasets.color_calibration import MIN_SIGNIFICANT_GAIN, NEAR_IDENTITY, estimate_color_camera
from neds_slam.value_range import AT_LEAST_ONE

def register(subparsers) -> None:
    """Add the `calibrate-color` sub-command."""
    parser = subparsers.add_parser(
        "calibrate-color", help="estimate the colour camera of an unregistered RGB-D recording",
        description="Estimate the colour camera of a recording whose colour and depth cameras differ (a raw "
                    "Kinect v1, 7-Scenes) from where the colour edges meet the depth outlines, and print it as "
                    "camera.yaml's `color:` block. See docs/datasets.md, 'Colour from a second camera'.")
    parser.add_argument("data", type=Path, help="the dataset folder (any layout)")
    parser.add_argument("--frames", type=int, default=12, help="frames to use, spread over the sequence (default 12)")
    parser.add_argument("--type", default="auto", help="dataset layout (default auto)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Estimate and print; returns 0, or 1 when the estimate does not improve the alignment enough."""
    check_options(args, {"--frames": AT_LEAST_ONE})
    dataset = datasets.open(args.data, DatasetConfig(type=args.type))
    if dataset.color_camera is not None:
        # Estimating again (new frames, a check): from the colour as it is stored, not as registered.
        print(f"# ignoring {dataset.color_camera_source}: estimating from the colour as it is stored")
        dataset.color_camera = dataset.color_camera_source = None
    start = time.perf_counter()
    result = estimate_color_camera(dataset, frames=args.frames)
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
