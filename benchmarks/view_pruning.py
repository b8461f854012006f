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
import statistics
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
import wsplat  # noqa: E402
from render import _timer  # noqa: E402
from room_scene import replica_camera, room_gaussians  # noqa: E402

from neds_slam.configs import ViewPruningConfig, ViewPruningMethod, VirtualViews  # noqa: E402
from neds_slam.gaussian_map import GaussianMap  # noqa: E402
from neds_slam.keyframes import View  # noqa: E402
from neds_slam.view_pruning import ViewConsistency, virtual_cameras  # noqa: E402


def _median(timed, fn, repeats: int) -> float:
    fn()  # warm: kernels compiled, allocator primed
    return statistics.median(timed(fn) for _ in range(repeats))


def measure(n: int, width: int, height: int, device: torch.device, repeats: int) -> dict:
    K = replica_camera(width, height).to(device)
    g = room_gaussians(n, focal=float(K[0, 0]), device=device)
    real = torch.eye(4, device=device)[None]
    cameras = torch.cat([real, virtual_cameras(real, torch.tensor([3.0], device=device), 10.0, VirtualViews.C)[0]])
    timed = _timer(device)
    row = {"n": n, "size": f"{width}x{height}", "cameras": int(cameras.shape[0])}
    row["visibility_ms"] = _median(timed, lambda: wsplat.visibility(g["means"], g["opacities"], cameras, K, width,
                                                                    height, radii=g["radii"]), repeats)
    row["render_fwd_ms"] = _median(timed, lambda: wsplat.render(g["means"], g["opacities"], g["colors"], cameras, K,
                                                                width, height, radii=g["radii"]), repeats)
    opacities = g["opacities"].clone().requires_grad_(True)

    def forward_backward():
        out = wsplat.render(g["means"], opacities, g["colors"], cameras, K, width, height, radii=g["radii"])
        out.color.sum().backward()
    row["render_fwd_bwd_ms"] = _median(timed, forward_backward, repeats)
    gmap = GaussianMap.from_tensors(g["means"], g["radii"], g["opacities"], g["colors"])
    depth = torch.full((height, width), 3.0, device=device)
    for w in (1, 5, 10):
        window = [View(frame_index=i, color=torch.zeros(height, width, 3, device=device), depth=depth,
                       camera_from_world=_orbit(i, device)) for i in range(w)]
        check = ViewConsistency(ViewPruningConfig(method=ViewPruningMethod.VCVP, keyframes=w))
        row[f"vcvp_w{w}_ms"] = _median(timed, lambda: check.outliers(gmap, window, K, width, height), repeats)
    return row


def _orbit(i: int, device) -> torch.Tensor:
    """Keyframe i of a short pan: 2 degrees of yaw apart."""
    import math
    angle = math.radians(2.0 * i)
    pose = torch.eye(4, device=device)
    pose[0, 0], pose[0, 2], pose[2, 0], pose[2, 2] = math.cos(angle), math.sin(angle), -math.sin(angle), math.cos(angle)
    return pose


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--sizes", type=int, nargs="*", default=None)
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    device = torch.device(args.device)
    cuda = device.type == "cuda"
    width, height = (1200, 680) if cuda else (160, 120)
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
    return 0


if __name__ == "__main__":
    sys.exit(main())
