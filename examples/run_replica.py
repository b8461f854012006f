"""Run neds_slam end to end: on the built-in synthetic room when no --data is given (not on Replica,
whatever the file's name says: the name stays because the Quick start and scripts call it), or on any
dataset folder (--data; Replica at full resolution with the replica preset, other layouts with theirs).

With no arguments: make (once, cached under data/synthetic_240x180/) the built-in synthetic room and run
the whole pipeline on it with the `synthetic` preset, semantics included (the room's GT labels and
simulated DINOv2-like features; docs/semantics.md), on the CPU or the GPU:

    python examples/run_replica.py

With `--data PATH`: a real Replica scene (NICE-SLAM layout) at full resolution with the `replica` preset:

    python examples/run_replica.py --data data/Replica/room0 --out runs/room0

Either writes the run folder (trajectories, metrics.json, plots, render grid, map.pt) to --out
(default runs/<scene name>) and prints the metrics table.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from neds_slam.cli import run_guarded, split_debug_flag
from neds_slam.commands.run import add_run_arguments, check_viewer_options, pick_device, resolve_config, run_sequence

DEFAULT_SCENE = Path("data/synthetic_240x180")
#: 240 x 180 and 45 frames keep the CPU demo at about 5 minutes on 2 cores; the synthetic preset is tuned
#: for it. (At 160 x 120 the occlusion edges, blended over ~1 px by every splat's 0.3 px^2 low-pass, are a
#: larger share of the pixels and depth L1 reads 1.13 cm; docs/slam.md.) The folder is named by size so
#: that a scene cached by an older default is not mistaken for this one.
DEFAULT_SCENE_ARGS = {"frames": 45, "width": 240, "height": 180, "seed": 0}


def synthetic_scene(path: Path = DEFAULT_SCENE) -> Path:
    """The default synthetic scene's folder, written on first use (into a temporary folder, then renamed).

    A folder cached before the scene had instance maps and the simulated features' parameters (which
    the synthetic preset's semantics read) is written again."""
    from neds_slam.datasets.synthetic import SIM_FEATURES_FILE

    if (path / "camera.yaml").is_file() and (path / SIM_FEATURES_FILE).is_file():
        return path
    if path.exists():
        print(f"{path} predates the instance maps and simulated features; writing it again")
        shutil.rmtree(path)
    from neds_slam.datasets.synthetic import write_synthetic_scene

    tmp = path.with_name(path.name + ".partial")
    shutil.rmtree(tmp, ignore_errors=True)
    print(f"writing the synthetic scene to {path} ({DEFAULT_SCENE_ARGS}) ...")
    write_synthetic_scene(tmp, **DEFAULT_SCENE_ARGS)
    tmp.rename(path)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="--debug: show the traceback of every error.")
    add_run_arguments(parser, data_required=False)
    argv, debug = split_debug_flag(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    return run_guarded(lambda: run(args), debug=debug)


def run(args: argparse.Namespace) -> int:
    device = pick_device(args.device)  # before anything is created
    check_viewer_options(args)
    data = args.data if args.data is not None else synthetic_scene()
    if args.data is not None and args.config is None:
        args.config = "replica"
    elif args.config is None:
        args.config = "synthetic"
    config = resolve_config(args, data)
    out = args.out or Path("runs") / (DEFAULT_SCENE.name if args.data is None else data.name)
    run_sequence(data, config, out, device, args.resume, args.overwrite, args.viewer, args.viewer_host)
    return 0


if __name__ == "__main__":
    sys.exit(main())
