"""`neds-slam run`: SLAM over an RGB-D sequence, writing a run folder."""

from __future__ import annotations

import argparse
import contextlib
import functools
from pathlib import Path

import torch

from neds_slam.commands.options import name_or_path_option, path_option  # every path option: an empty one is refused
from neds_slam import datasets
from neds_slam.datasets.config import DATASET_TYPES
from neds_slam.configs import SlamConfig, load_config
from neds_slam.commands.options import OptionError, pick_device  # noqa: F401  (pick_device kept importable from here)
from neds_slam.run import sequence

#: The preset used when --config is not given, by detected dataset layout.
DEFAULT_PRESETS = {"synthetic": "synthetic", "replica": "replica", "tum": "tum", "scannet": "scannet", "own": "replica"}

#: Where the viewer listens unless --viewer-host says otherwise: this machine only.
VIEWER_HOST_DEFAULT = "127.0.0.1"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `run` sub-command."""
    parser = subparsers.add_parser("run", help="run SLAM on an RGB-D sequence", description=__doc__)
    add_run_arguments(parser, data_required=True)
    parser.set_defaults(func=main)


def add_run_arguments(parser: argparse.ArgumentParser, *, data_required: bool) -> None:
    """The flags shared by `neds-slam run` and examples/run_replica.py."""
    parser.add_argument("--data", type=path_option, required=data_required, help="dataset folder (layout auto-detected)")
    parser.add_argument("--config", type=name_or_path_option, default=None,
                        help="preset name (synthetic, replica, tum, scannet, ci) or a YAML file; default by layout")
    parser.add_argument("--out", type=path_option, default=None, help="run folder (default runs/<dataset name>)")
    parser.add_argument("--device", default=None, help="cpu or cuda[:N] (default: cuda when available)")
    parser.add_argument("--dataset-type", choices=DATASET_TYPES, default=None,
                        help="force the folder's layout instead of recognising it (default auto)")
    parser.add_argument("--frames", type=parse_frames, default=None, metavar="A:B:S",
                        help="frame range start:stop:stride (any part may be empty)")
    parser.add_argument("--downscale", type=float, default=None, help="divide the image size by this factor")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out (from its checkpoint); its config must match")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the run in --out, or write into a non-empty folder that is not a run folder")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--realtime", action="store_true",
                        help="track the next frame while the current one is mapped (run.concurrent: true)")
    parser.add_argument("--viewer", type=port_number, nargs="?", const=8080, default=None, metavar="PORT",
                        help="watch the run in a browser at http://localhost:PORT (default 8080; needs viser)")
    parser.add_argument("--viewer-host", default=None,
                        help="interface the viewer listens on (default localhost; others are warned about)")


def port_number(text: str) -> int:
    """A TCP port 0-65535 (0: any free one), for argparse."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 0-65535, got {port}")
    return port


def parse_frames(text: str) -> tuple[int | None, int | None, int | None]:
    """'A:B:S' -> (start, stop, stride), each None when empty; 'A:B' and 'A' work too."""
    parts = text.split(":")
    if len(parts) > 3:
        raise argparse.ArgumentTypeError(f"--frames: expected A:B:S, got {text!r}")
    try:
        values = [int(p) if p.strip() else None for p in parts] + [None] * (3 - len(parts))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--frames: expected integers in A:B:S, got {text!r}") from None
    if values[2] is not None and values[2] < 1:
        raise argparse.ArgumentTypeError(f"--frames: stride must be >= 1, got {values[2]}")
    return values[0], values[1], values[2]


def resolve_config(args: argparse.Namespace, data: Path) -> SlamConfig:
    """The run's config: the preset or file, with --frames, --downscale, --no-progress and --realtime
    applied on top."""
    dataset_type = getattr(args, "dataset_type", None)
    name = args.config
    if name is None:
        layout = dataset_type if dataset_type not in (None, "auto") else datasets.detect_layout(data)
        name = DEFAULT_PRESETS.get(layout, "replica")
    overrides: dict = {"dataset": {}}
    if dataset_type is not None:
        overrides["dataset"]["type"] = dataset_type
    if args.frames is not None:
        start, stop, stride = args.frames
        overrides["dataset"].update({k: v for k, v in (("start", start), ("stop", stop), ("stride", stride)) if v is not None})
    if args.downscale is not None:
        overrides["dataset"]["downscale"] = args.downscale
    if args.no_progress:
        overrides.setdefault("run", {})["progress"] = False
    if getattr(args, "realtime", False):
        overrides.setdefault("run", {})["concurrent"] = True
    return load_config(name, overrides=overrides)


def run_sequence(data: Path, config: SlamConfig, out: Path | None, device: torch.device, resume: bool,
                 overwrite: bool = False, viewer_port: int | None = None, viewer_host: str = "127.0.0.1") -> dict:
    """Open the dataset with the config's dataset section and run the pipeline into `out` (with the live
    viewer on `viewer_port` when given)."""
    if viewer_port is None:
        return sequence.run_sequence(data, config, out, device, resume, overwrite)
    return sequence.run_sequence(data, config, out, device, resume, overwrite,
                                 observe=functools.partial(_live_viewer, viewer_port, viewer_host))


@contextlib.contextmanager
def _live_viewer(port: int, host: str, dataset, out: Path):
    """The live viewer's server on `port`, stopped when the run ends; says how much it cost after a run."""
    from neds_slam.viewer.live import LiveViewer  # viser only when the viewer is asked for
    from neds_slam.viewer.server import open_viewer

    viewer = open_viewer(port, host, title=f"neds_slam: {dataset.name}", host_option="--viewer-host",
                         port_option="--viewer")
    try:
        observer = LiveViewer(viewer, dataset.gt_world_from_camera() if dataset.has_poses else None)
        yield observer
        print(f"viewer: {observer.updates} updates took {observer.seconds:.1f} s; look at the saved map with "
              f"neds-slam view {out}")
    finally:
        viewer.stop()


def check_viewer_options(args: argparse.Namespace) -> None:
    """The viewer's options, before anything is created: `--viewer-host` needs `--viewer` (it was dropped
    without a word), and the host must be one this machine can listen on (one that is not hung, silently).

    Raises:
        OptionError, ViewerAddressError: naming the option.
    """
    if args.viewer is None:
        if args.viewer_host is not None:
            raise OptionError("--viewer-host: given without --viewer; add --viewer [PORT] to open the viewer")
        args.viewer_host = VIEWER_HOST_DEFAULT
        return
    if args.viewer_host is None:
        args.viewer_host = VIEWER_HOST_DEFAULT
    from neds_slam.viewer.server import check_listen_address

    check_listen_address(args.viewer_host, "--viewer-host")


def main(args: argparse.Namespace) -> int:
    """Entry point of `neds-slam run`."""
    device = pick_device(args.device)  # before anything is created
    check_viewer_options(args)
    config = resolve_config(args, args.data)
    run_sequence(args.data, config, args.out, device, args.resume, args.overwrite, args.viewer, args.viewer_host)
    return 0


__all__ = ["add_run_arguments", "main", "parse_frames", "pick_device", "register", "resolve_config", "run_sequence"]
