"""The semantic map's quality on a small synthetic room, end to end on the CPU (issue 27's checks):

    python benchmarks/semantic_quality.py OUT_DIR [--check gt noisy pred] [--decoder mlp|code_book]
        [--mapping-loss code_book_l1|cross_entropy] [--readout gaussian_classes|rendered_code] [--size 120x90]

Makes the room (24 frames, seed 0) and the cell model's head (semantic_pred/) under OUT_DIR once, then runs
SLAM with semantics (synthetic preset at 15 tracking / 15 mapping / 60 final iterations) for each check:
  gt:    the GT head with simulated features: every class should keep IoU >= 0.5 and the mIoU >= 0.9;
  noisy: the simulated noisy head with no features (the map alone fuses): mIoU >= the head's + 0.10;
  pred:  the same with the independent cell head read from semantic_pred/;
  noisy_sim: the noisy head with the simulated features (Table 6's setting; the same +0.10 verdict).
`--set KEY=VALUE` (repeatable) changes any config key by its dotted path, e.g. `--set
semantics.representation=label_colors` (Base_S) or `--set mapping.lr.features=0.01`.
Prints one line per check with the mIoU, the head's, the worst classes and the verdict. Each run takes
about 75 s on one core. All inputs are simulations. The semantic options default to the config's
defaults; `--decoder mlp --mapping-loss cross_entropy --readout rendered_code` is efc50ec's method.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from neds_slam import datasets  # noqa: E402
from neds_slam.configs import load_config  # noqa: E402
from neds_slam.configs.loader import merge_trees  # noqa: E402
from neds_slam.datasets.synthetic import write_synthetic_scene  # noqa: E402
from neds_slam.run import run as run_slam  # noqa: E402
from neds_slam.semantics.simulated_predictions import CellNoise, write_cell_noise_predictions  # noqa: E402
from neds_slam.sweeps.spec import nested  # noqa: E402
from toolkit.recording import add_record_option, write_if_asked  # noqa: E402

FRAMES = 24
QUICK = {"tracking": {"iterations": 15}, "mapping": {"iterations": 15, "final_iterations": 60},
         "run": {"eval_stride": 3, "warmup": False, "progress": False}}
CHECKS = {"gt": {"head": "gt"}, "noisy": {"head": "noisy", "features": "none"},
          "pred": {"head": "pred", "features": "none"}, "noisy_sim": {"head": "noisy", "features": "sim"}}


def make_room(folder: Path, width: int, height: int, frames: int = FRAMES) -> Path:
    """The room (seed 0) and its cell-noise head under folder, made once."""
    if not (folder / "semantic_pred").is_dir():
        write_synthetic_scene(folder, frames=frames, width=width, height=height, seed=0)
        opened = datasets.open(folder, load_config("synthetic").dataset)
        write_cell_noise_predictions(opened, CellNoise(), opened.num_classes)
    return folder


def dotted_overrides(items: list[str]) -> dict:
    """['a.b=1', ...] -> {'a': {'b': 1}} (values parsed as YAML)."""
    import yaml

    return nested({key: yaml.safe_load(value) for key, _, value in (item.partition("=") for item in items)})


def verdict(check: str, metrics: dict) -> str:
    per_class = metrics["miou_per_class"]
    if check == "gt":
        ok = min(per_class.values()) >= 0.5 and metrics["miou"] >= 0.9
    else:
        ok = metrics["miou"] >= metrics["miou_head"] + 0.10
    return "meets the target" if ok else "misses the target"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--check", nargs="+", choices=sorted(CHECKS), default=sorted(CHECKS))
    parser.add_argument("--decoder", choices=["mlp", "code_book"], default=None)
    parser.add_argument("--mapping-loss", choices=["code_book_l1", "cross_entropy"], default=None)
    parser.add_argument("--readout", choices=["gaussian_classes", "rendered_code"], default=None)
    parser.add_argument("--size", default="120x90", help="WIDTHxHEIGHT of the room")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a config key by its dotted path and a YAML value (repeatable)")
    parser.add_argument("--frames", type=int, default=FRAMES, help="frames of the room")
    add_record_option(parser)
    args = parser.parse_args(argv)
    rows = []
    width, height = (int(v) for v in args.size.split("x"))
    room = make_room(args.out / (f"room_{args.size}" + ("" if args.frames == FRAMES else f"_{args.frames}f")), width,
                     height, args.frames)
    for check in args.check:
        chosen = {"decoder": args.decoder, "mapping_loss": args.mapping_loss, "readout": args.readout}
        semantics = {**CHECKS[check], **{k: v for k, v in chosen.items() if v is not None}}
        overrides = merge_trees({**QUICK, "semantics": semantics}, dotted_overrides(args.set))
        config = load_config("synthetic", overrides=overrides)
        method = f"{config.semantics.decoder.value}_{config.semantics.mapping_loss.value}_{config.semantics.readout.value}"
        if args.set:
            method += "_" + "_".join(re.sub(r"[^A-Za-z0-9.]+", "-", item) for item in args.set)
        run_dir = args.out / f"{check}_{method}_{args.size}"
        metrics = run_slam(datasets.open(room, config.dataset), config, run_dir, device="cpu", overwrite=True)
        worst = sorted(metrics["miou_per_class"].items(), key=lambda item: item[1])[:3]
        print(f"RESULT {check} {method} {args.size}: mIoU {metrics['miou']:.3f}, head {metrics['miou_head']:.3f}, "
              f"worst {', '.join(f'{k} {v:.2f}' for k, v in worst)}: {verdict(check, metrics)}")
        rows.append({"check": check, "method": method, "size": args.size, "miou": metrics["miou"],
                     "miou_head": metrics["miou_head"], "worst_class": worst[0][0], "worst_class_iou": worst[0][1],
                     "verdict": verdict(check, metrics)})
    write_if_asked(args.record, "semantic_quality", rows, script=__file__, argv=argv)
    return 0


if __name__ == "__main__":
    sys.exit(main())
