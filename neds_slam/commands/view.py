"""`neds-slam view`: fly through a saved map in the browser (a run folder or a 3DGS .ply; needs viser)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from neds_slam.commands.options import path_option  # every path option: an empty one is refused
from neds_slam.commands.options import check_options
from neds_slam.commands.run import port_number
from neds_slam.common.value_range import AT_LEAST_ONE


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `view` sub-command."""
    parser = subparsers.add_parser("view", help="look at a saved map in the browser", description=__doc__)
    parser.add_argument("path", type=path_option, help="a run folder (map.pt, trajectories, semantics) or a .ply map")
    parser.add_argument("--port", type=port_number, default=8080, help="TCP port (default 8080)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="interface to listen on (default localhost; others are warned about)")
    parser.add_argument("--max-splats", type=int, default=None,
                        help="draw at most this many Gaussians (a seeded subset; default 300000)")
    parser.set_defaults(func=main)


def serve(path: Path, port: int, host: str = "127.0.0.1", max_splats: int | None = None):
    """Start a viewer showing the saved map at `path`; returns the running MapViewer (stop() it)."""
    from neds_slam.viewer.saved import DEFAULT_MAX_SPLATS, load_saved_scene, show_saved_scene
    from neds_slam.viewer.server import import_viser, open_viewer

    import_viser()  # before the map is loaded: say at once when the extra is missing
    scene = load_saved_scene(path)
    viewer = open_viewer(port, host, title=f"neds_slam: {path.name}")
    show_saved_scene(viewer, scene, max_splats=max_splats or DEFAULT_MAX_SPLATS)
    return viewer


def main(args: argparse.Namespace) -> int:
    """Entry point of `neds-slam view`: serve until Ctrl-C."""
    check_options(args, {"--max-splats": AT_LEAST_ONE})
    from neds_slam.viewer.server import check_listen_address

    check_listen_address(args.host, "--host")  # before the map is read: an address not on this machine hung
    viewer = serve(args.path, args.port, args.host, args.max_splats)
    print("Ctrl-C to stop")
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        return 0
    finally:
        viewer.stop()
