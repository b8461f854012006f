"""What the live viewer costs the SLAM loop (issue 19: at most 5 %), on the synthetic room.

Runs the same short SLAM (after one unreported warm-up run) and reports each loop's seconds against the
run without a viewer:
  none          no viewer (the mean of a run before the others and one after them)
  closed page   the viewer's server up, no page open (the observer checks the client list and returns)
  open page     the page counted as open, nothing drawing it: what the SLAM side pays (renders of the
                current frame, host copies of the map, serialisation), default throttling
  browser       a real headless Chromium page open on the same machine (software WebGL): on a 2-core VM
                the browser competes with the SLAM for the cores, so this is a worst case; a user's
                browser normally runs on another machine (SSH tunnel)

    python benchmarks/viewer_overhead.py --device cpu --width 160 --height 120 --frames 20
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from neds_slam import datasets  # noqa: E402
from neds_slam.configs import load_config  # noqa: E402
from neds_slam.datasets.synthetic import write_synthetic_scene  # noqa: E402
from neds_slam.run import run as run_slam  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402


def loop_seconds(scene: Path, config, device: str, out: Path, observer=None) -> float:
    """The SLAM loop's seconds of one run of the scene (metrics.json's loop_seconds)."""
    metrics = run_slam(datasets.open(scene, config.dataset), config, out, device=device, observer=observer)
    return float(metrics["loop_seconds"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--height", type=int, default=120)
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--config", default="synthetic", help="the runs' preset or YAML file (semantics are turned off)")
    parser.add_argument("--json", type=Path, default=None, help="also write the rows here")
    parser.add_argument("--no-browser", action="store_true", help="leave out the headless Chromium row")
    add_record_option(parser)
    args = parser.parse_args(argv)

    from neds_slam.viewer.live import LiveViewer
    from neds_slam.viewer.server import MapViewer

    work = Path(tempfile.mkdtemp(prefix="viewer_overhead_"))
    scene = write_synthetic_scene(work / "scene", frames=args.frames, width=args.width, height=args.height, seed=0)
    config = load_config(args.config, overrides={"run": {"progress": False}, "semantics": {"enabled": False}})
    loop_seconds(scene, config, args.device, work / "warm")  # first-use costs of the process, not reported
    rows = {"none": loop_seconds(scene, config, args.device, work / "none")}

    viewer = MapViewer(port=0)
    try:
        rows["closed page"] = loop_seconds(scene, config, args.device, work / "closed", LiveViewer(viewer))
        real_has_clients = viewer.has_clients
        viewer.has_clients = lambda: True
        observer = LiveViewer(viewer)
        rows["open page"] = loop_seconds(scene, config, args.device, work / "open", observer)
        viewer.has_clients = real_has_clients
        updates = {"open page": observer.updates}
        chromium = None if args.no_browser else (shutil.which("chromium") or shutil.which("chromium-browser"))
        if chromium:
            browser = subprocess.Popen([chromium, "--headless", "--no-sandbox", "--enable-unsafe-swiftshader",
                                        "--use-angle=swiftshader", "--remote-debugging-port=0",
                                        "--window-size=900,650", viewer.url],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            try:
                deadline = time.time() + 60
                while not viewer.has_clients() and time.time() < deadline:
                    time.sleep(0.5)
                if viewer.has_clients():
                    observer = LiveViewer(viewer)
                    rows["browser"] = loop_seconds(scene, config, args.device, work / "browser", observer)
                    updates["browser"] = observer.updates
            finally:
                browser.terminate()
                browser.wait(timeout=30)
    finally:
        viewer.stop()
    # Without a viewer again, last: the two runs bracket the others, and their mean is the baseline.
    rows["none"] = 0.5 * (rows["none"] + loop_seconds(scene, config, args.device, work / "none_again"))
    base = rows["none"]
    print(f"| viewer ({args.width} x {args.height}, {args.frames} frames, {args.device}) | SLAM loop s | overhead | updates |")
    print("|---|---:|---:|---:|")
    for name, seconds in rows.items():
        print(f"| {name} | {seconds:.1f} | {100 * (seconds / base - 1):+.1f} % | {updates.get(name, '-')} |")
    write_if_asked(args.record, "viewer_overhead",
                   [{"viewer": name, "width": args.width, "height": args.height, "frames": args.frames,
                     "loop_s": seconds, "overhead_percent": 100 * (seconds / base - 1), "updates": updates.get(name)}
                    for name, seconds in rows.items()], script=__file__, argv=argv)
    if args.json:
        args.json.write_text(json.dumps({"rows": rows, "updates": updates, "args": vars(args) | {"json": str(args.json)}},
                                        indent=2))
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
