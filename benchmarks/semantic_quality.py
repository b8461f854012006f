"""The semantic map's quality on a small synthetic room, end to end on the CPU (issue 27's checks):

    python benchmarks/semantic_quality.py OUT_DIR [--check gt noisy pred] [--decoder mlp|code_book] [--size 120x90]

Makes the room (24 frames, seed 0) and the cell model's head (semantic_pred/) under OUT_DIR once, then runs
SLAM with semantics (synthetic preset at 15 tracking / 15 mapping / 60 final iterations) for each check:
  gt:    the GT head with simulated features: every class should keep IoU >= 0.5 and the mIoU >= 0.9;
  noisy: the simulated noisy head with no features (the map alone fuses): mIoU >= the head's + 0.10;
  pred:  the same with the independent cell head read from semantic_pred/.
Prints one line per check with the mIoU, the head's, the worst classes and the verdict. Each run takes
about 75 s on one core. All inputs are simulations.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from neds_slam import datasets, pipeline  # noqa: E402
from neds_slam.configs import load_config  # noqa: E402
from neds_slam.datasets.synthetic import write_synthetic_scene  # noqa: E402
from neds_slam.semantics.simulated_predictions import CellNoise, write_cell_noise_predictions  # noqa: E402

FRAMES = 24
QUICK = {"tracking": {"iterations": 15}, "mapping": {"iterations": 15, "final_iterations": 60},
         "run": {"eval_stride": 3, "warmup": False, "progress": False}}
CHECKS = {"gt": {"head": "gt"}, "noisy": {"head": "noisy", "features": "none"},
          "pred": {"head": "pred", "features": "none"}}


def make_room(folder: Path, width: int, height: int) -> Path:
    if not (folder / "semantic_pred").is_dir():
        write_synthetic_scene(folder, frames=FRAMES, width=width, height=height, seed=0)
        opened = datasets.open(folder, load_config("synthetic").dataset)
        write_cell_noise_predictions(opened, CellNoise(), opened.num_classes)
    return folder


def verdict(check: str, metrics: dict) -> str:
    per_class = metrics["miou_per_class"]
    if check == "gt":
        ok = min(per_class.values()) >= 0.5 and metrics["miou"] >= 0.9
    else:
        ok = metrics["miou"] >= metrics["miou_head"] + 0.10
    return "meets the target" if ok else "misses the target"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--check", nargs="+", choices=sorted(CHECKS), default=sorted(CHECKS))
    parser.add_argument("--decoder", choices=["mlp", "code_book"], default="mlp")
    parser.add_argument("--size", default="120x90", help="WIDTHxHEIGHT of the room")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.split("x"))
    room = make_room(args.out / f"room_{args.size}", width, height)
    for check in args.check:
        semantics = {**CHECKS[check], "decoder": args.decoder}
        config = load_config("synthetic", overrides={**QUICK, "semantics": semantics})
        run_dir = args.out / f"{check}_{args.decoder}_{args.size}"
        metrics = pipeline.run(datasets.open(room, config.dataset), config, run_dir, device="cpu", overwrite=True)
        worst = sorted(metrics["miou_per_class"].items(), key=lambda item: item[1])[:3]
        print(f"RESULT {check} {args.decoder} {args.size}: mIoU {metrics['miou']:.3f}, head {metrics['miou_head']:.3f}, "
              f"worst {', '.join(f'{k} {v:.2f}' for k, v in worst)}: {verdict(check, metrics)}")


if __name__ == "__main__":
    main()
