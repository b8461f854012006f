"""wsplat beside gsplat in one process, on the same scene and card: forward (inputs requiring grad, and
under torch.no_grad), forward + backward, and the ratio wsplat / gsplat of each.

    python benchmarks/side_by_side.py                          # CUDA: N = 100k, 1M, 3M at 1200 x 680
    python benchmarks/side_by_side.py --sizes 100000 --features 0 3 --json out.json
    python benchmarks/side_by_side.py --device cpu --sizes 2000 --width 160 --height 120   # wsplat alone

gsplat is optional (`pip install -e ".[bench]"`, which needs a CUDA toolchain for its extension): without
it, or on the CPU, only wsplat's columns are filled and the ratios say n/a. The scene is the room of
benchmarks/toolkit/scenes.py, isotropic (gsplat gets each radius as three equal scales and identity
rotations), with `--features` extra channels beside the colour. Both render colour + accumulated depth
(gsplat's "RGB+D", packed=False; wsplat's depth is the same sum of w z). CUDA events, median of
`--repeats` after `--warmup`; the renderers alternate per case, so both see the same clocks. The table
also gives the mean absolute colour difference of the two images (the two differ in their 2D filter:
gsplat dilates each splat by 0.3 px, so it is not 0).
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
from toolkit.scenes import make_case  # noqa: E402
from toolkit.timing import measure  # noqa: E402

MODES = ("forward", "forward_no_grad", "forward_backward")


def load_gsplat(device: torch.device):
    """gsplat's `rasterization`, or None with the reason when it cannot run here."""
    if device.type != "cuda":
        return None, "gsplat runs on CUDA only"
    try:
        from gsplat import rasterization
    except ImportError as error:
        return None, f"gsplat is not installed ({error}); pip install -e \".[bench]\""
    return rasterization, None


def make_scene(n: int, width: int, height: int, features: int, device: torch.device, seed: int = 0) -> dict:
    """render.py's case (the room's Gaussians requiring grad, the camera, fixed cotangents) with the
    cotangents stacked as the images are: colour, features, depth."""
    params, view, K, cotangent = make_case(n, width, height, features, device, seed)
    parts = [cotangent["color"]] + ([cotangent["features"]] if features else []) + [cotangent["depth"][..., None]]
    return dict(params=params, K=K, view=view, width=width, height=height, cotangents=torch.cat(parts, dim=-1))


def wsplat_images(scene: dict) -> torch.Tensor:
    """[H, W, 3 + D + 1]: colour, features and accumulated depth from wsplat."""
    p = scene["params"]
    out = wsplat.render(p["means"], p["opacities"], p["colors"], scene["view"], scene["K"], scene["width"],
                        scene["height"], radii=p["radii"], features=p.get("features"))
    parts = [out.color] + ([out.features] if out.features is not None else []) + [out.depth[..., None]]
    return torch.cat(parts, dim=-1)


def gsplat_images(rasterization, scene: dict) -> torch.Tensor:
    """The same images from gsplat: channels [colour, features] with RGB+D's depth last."""
    p = scene["params"]
    n = p["means"].shape[0]
    channels = p["colors"] if "features" not in p else torch.cat([p["colors"], p["features"]], dim=1)
    quats = torch.zeros(n, 4, device=p["means"].device)
    quats[:, 0] = 1.0
    images, _, _ = rasterization(p["means"], quats, p["radii"][:, None].expand(n, 3), p["opacities"], channels,
                                 scene["view"][None], scene["K"][None], scene["width"], scene["height"],
                                 render_mode="RGB+D", packed=False)
    return images[0]


def time_modes(render, scene: dict, device: torch.device, warmup: int, repeats: int) -> dict[str, float]:
    """Median ms of each of MODES for render(scene) -> [H, W, C] images."""
    def forward_backward():
        (render(scene) * scene["cotangents"]).sum().backward()

    results = {}
    for mode, fn, grad in (("forward", lambda: render(scene), True), ("forward_no_grad", lambda: render(scene), False),
                           ("forward_backward", forward_backward, True)):
        with torch.set_grad_enabled(grad):
            results[mode] = measure(fn, device, warmup=warmup, repeats=repeats).median_ms
    return results


def run_case(n: int, width: int, height: int, features: int, device: torch.device, rasterization, warmup: int,
             repeats: int) -> dict:
    """One row: both renderers' times and ratios, and how far apart their colour images are."""
    scene = make_scene(n, width, height, features, device)
    row = {"n": n, "features": features, "wsplat": time_modes(wsplat_images, scene, device, warmup, repeats)}
    if rasterization is not None:
        gsplat = lambda s: gsplat_images(rasterization, s)  # noqa: E731
        row["gsplat"] = time_modes(gsplat, scene, device, warmup, repeats)
        row["ratio"] = {mode: row["wsplat"][mode] / row["gsplat"][mode] for mode in MODES}
        with torch.no_grad():
            row["mean_abs_color_diff"] = float((wsplat_images(scene)[..., :3] - gsplat(scene)[..., :3]).abs().mean())
    return row


def table(rows: list[dict]) -> str:
    """The rows as a markdown table: ms of each renderer per mode, and wsplat / gsplat."""
    def cell(row, side, mode, digits=3):
        value = row.get(side, {}).get(mode)
        return "n/a" if value is None else f"{value:.{digits}f}"

    header = ["N", "features"] + [f"{side} {mode}" for side in ("gsplat", "wsplat") for mode in MODES] + \
             [f"ratio {mode}" for mode in MODES] + ["colour diff"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---:|" * len(header)]
    for row in rows:
        cells = [str(row["n"]), str(row["features"])]
        cells += [cell(row, side, mode) for side in ("gsplat", "wsplat") for mode in MODES]
        cells += [cell(row, "ratio", mode, 2) for mode in MODES]
        diff = row.get("mean_abs_color_diff")
        cells.append("n/a" if diff is None else f"{diff:.3f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--sizes", type=int, nargs="+", default=[100_000, 1_000_000, 3_000_000])
    parser.add_argument("--features", type=int, nargs="+", default=[0, 3], help="extra channels beside colour")
    parser.add_argument("--width", type=int, default=1200)
    parser.add_argument("--height", type=int, default=680)
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--json", type=Path, help="also write the rows here")
    add_record_option(parser)
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    rasterization, why_not = load_gsplat(device)
    if why_not:
        print(f"# wsplat alone: {why_not}")
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"
    print(f"# {name}, {args.width} x {args.height}, median of {args.repeats} after {args.warmup} (ms)")
    rows = [run_case(n, args.width, args.height, f, device, rasterization, args.warmup, args.repeats)
            for n in args.sizes for f in args.features]
    print(table(rows))
    if args.json:
        args.json.write_text(json.dumps({"device": name, "rows": rows}, indent=1))
    write_if_asked(args.record, "side_by_side", [flat_row(row) for row in rows], script=__file__, argv=argv,
                   notes=why_not)
    return 0


def flat_row(row: dict) -> dict:
    """A row in the results schema: `<renderer>_<mode>_median_ms`, `ratio_<mode>`, absent renderers null."""
    out = {"n": row["n"], "features": row["features"]}
    for side in ("gsplat", "wsplat"):
        out.update({f"{side}_{mode}_median_ms": row.get(side, {}).get(mode) for mode in MODES})
    out.update({f"ratio_{mode}": row.get("ratio", {}).get(mode) for mode in MODES})
    out["mean_abs_color_diff"] = row.get("mean_abs_color_diff")
    return out


if __name__ == "__main__":
    raise SystemExit(main())
