"""What a finished semantic run's map holds, class by class: the evidence for where a class was lost.

    python benchmarks/semantic_codes.py RUN_FOLDER [RUN_FOLDER ...]

Per run: the map's Gaussians and how many of their code entries sit within 0.02 of the sigmoid's ends (0 or
1, where a code gets no gradient through the encoder and 3-d codes crowd into 8 corners); then per class the
Gaussians whose code decodes to it, the IoU of the map's decoded render (`miou_per_class`) and of the 2D
networks alone (`miou_2d_per_class`, metrics.json). A class with a good 2D IoU and few Gaussians was lost by
the map; one with a poor 2D IoU was never learned by the networks.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from neds_slam.semantics.fusion import SavedSemantics  # noqa: E402
from neds_slam.slam.map.gaussian_map import GaussianMap  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402

SATURATION_MARGIN = 0.02


def describe(run: Path, rows: list[dict] | None = None) -> str:
    """One run's table (markdown); its class rows are appended to `rows` when given."""
    metrics = json.loads((run / "metrics.json").read_text())
    gmap = GaussianMap.load(run / "map.pt", device="cpu")
    semantics = SavedSemantics.load(run / "semantics.pt")
    codes = gmap.features
    lines = [f"### {run}", ""]
    if codes is None:
        return "\n".join(lines + ["(no per-Gaussian codes)"])
    saturated = ((codes < SATURATION_MARGIN) | (codes > 1 - SATURATION_MARGIN)).float().mean().item()
    classes = semantics.decode(codes)
    counts = torch.bincount(classes, minlength=semantics.num_classes)
    lines += [f"{codes.shape[0]} Gaussians, {codes.shape[1]}-d codes; entries within {SATURATION_MARGIN} of 0 or 1: "
              f"{100 * saturated:.1f} %; mIoU map {metrics.get('miou')}, 2D networks {metrics.get('miou_2d')}, "
              f"head {metrics.get('miou_head')}", "",
              "| class | Gaussians decoded to it | map IoU | 2D IoU |", "|---|---:|---:|---:|"]
    map_iou, net_iou = metrics.get("miou_per_class") or {}, metrics.get("miou_2d_per_class") or {}
    for class_id in range(1, semantics.num_classes):
        name = semantics.class_names.get(class_id, str(class_id))
        if name not in map_iou and counts[class_id] == 0:
            continue
        iou = lambda table: "-" if table.get(name) is None else f"{table[name]:.3f}"  # noqa: E731
        lines.append(f"| {name} | {int(counts[class_id])} | {iou(map_iou)} | {iou(net_iou)} |")
        if rows is not None:
            rows.append({"run": str(run), "class": name, "gaussians": int(counts[class_id]),
                         "map_iou": map_iou.get(name), "iou_2d": net_iou.get(name), "saturated_fraction": saturated})
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="finished run folders (metrics.json, map.pt, semantics.pt)")
    add_record_option(parser)
    args = parser.parse_args(argv)
    rows: list[dict] = []
    for run in args.runs:
        print(describe(run, rows) + "\n")
    if rows:
        write_if_asked(args.record, "semantic_codes", rows, script=__file__, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
