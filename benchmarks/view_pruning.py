"""Times what VCVP costs per keyframe on the room scene: the visibility-only pass (wsplat.visibility) of
the keyframe and its virtual views, against rendering the same cameras in full (forward only, and forward
+ backward), and the whole outlier test (ViewConsistency.outliers) for 1, 5 and 10 keyframes.

    python benchmarks/view_pruning.py                  # CUDA if present: N = 100k, 1M at 1200 x 680
    python benchmarks/view_pruning.py --device cpu     # CPU at 160 x 120, N = 20k

Prints a table (median ms over repeats); --json PATH also writes the numbers.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wsplat  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402
from toolkit.scenes import room_at_replica_camera, yaw_pose  # noqa: E402
from toolkit import timing  # noqa: E402

from neds_slam.configs import ViewPruningConfig, ViewPruningMethod, VirtualViews  # noqa: E402
from neds_slam.slam.map.gaussian_map import GaussianMap  # noqa: E402
from neds_slam.slam.map.view_pruning import ViewConsistency, virtual_cameras  # noqa: E402
from neds_slam.slam.view import View  # noqa: E402


def _median(fn, device: torch.device, repeats: int) -> float:
    """Median ms of fn after one warm-up call (kernels compiled, allocator primed)."""
    return timing.measure(fn, device, warmup=1, repeats=repeats).median_ms


def measure(n: int, width: int, height: int, device: torch.device, repeats: int) -> dict:
    K, g = room_at_replica_camera(n, width, height, device)
    real = torch.eye(4, device=device)[None]
    cameras = torch.cat([real, virtual_cameras(real, torch.tensor([3.0], device=device), 10.0, VirtualViews.C)[0]])
    row = {"n": n, "size": f"{width}x{height}", "cameras": int(cameras.shape[0])}
    row["visibility_ms"] = _median(lambda: wsplat.visibility(g["means"], g["opacities"], cameras, K, width,
                                                             height, radii=g["radii"]), device, repeats)
    row["render_fwd_ms"] = _median(lambda: wsplat.render(g["means"], g["opacities"], g["colors"], cameras, K,
                                                         width, height, radii=g["radii"]), device, repeats)
    opacities = g["opacities"].clone().requires_grad_(True)

    def forward_backward():
        out = wsplat.render(g["means"], opacities, g["colors"], cameras, K, width, height, radii=g["radii"])
        out.color.sum().backward()
    row["render_fwd_bwd_ms"] = _median(forward_backward, device, repeats)
    gmap = GaussianMap.from_tensors(g["means"], g["radii"], g["opacities"], g["colors"])
    depth = torch.full((height, width), 3.0, device=device)
    for w in (1, 5, 10):
        window = [View(frame_index=i, color=torch.zeros(height, width, 3, device=device), depth=depth,
                       camera_from_world=yaw_pose(2.0 * i, device=device)) for i in range(w)]  # a short pan
        check = ViewConsistency(ViewPruningConfig(method=ViewPruningMethod.VCVP, keyframes=w))
        row[f"vcvp_w{w}_ms"] = _median(lambda: check.outliers(gmap, window, K, width, height), device, repeats)
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--sizes", type=int, nargs="*", default=None)
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--width", type=int, default=None, help="default 1200 on CUDA, 160 on the CPU")
    parser.add_argument("--height", type=int, default=None, help="default 680 on CUDA, 120 on the CPU")
    add_record_option(parser)
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    cuda = device.type == "cuda"
    width, height = args.width or (1200 if cuda else 160), args.height or (680 if cuda else 120)
    sizes = args.sizes or ([100_000, 1_000_000] if cuda else [20_000])
    repeats = args.repeats or (20 if cuda else 3)
    rows = [measure(n, width, height, device, repeats) for n in sizes]
    name = torch.cuda.get_device_name(device) if cuda else "CPU"
    print(f"VCVP cost on {name} ({rows[0]['cameras']} cameras: a keyframe and its 4 virtual views; median ms)")
    print("| N | size | visibility only | render fwd | render fwd+bwd | VCVP w1 | VCVP w5 | VCVP w10 |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['n']:,} | {r['size']} | {r['visibility_ms']:.2f} | {r['render_fwd_ms']:.2f} | "
              f"{r['render_fwd_bwd_ms']:.2f} | {r['vcvp_w1_ms']:.2f} | {r['vcvp_w5_ms']:.2f} | {r['vcvp_w10_ms']:.2f} |")
    if args.json:
        args.json.write_text(json.dumps({"device": name, "rows": rows}, indent=1))
    write_if_asked(args.record, "view_pruning", rows, script=__file__, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
