"""Writes a simulated view-inconsistent head's labels as DATA/semantic_pred/ (the `pred` head's files), from
the dataset's GT labels with the cell noise model (neds_slam.semantics.simulated_predictions), and prints
its mIoU against the GT.

    python benchmarks/make_pred_labels.py DATA [--seed 1] [--cells 24] [--cell-flip 0.35] [--pixel-flip 0.1]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from neds_slam import datasets  # noqa: E402
from neds_slam.semantics.simulated_predictions import CellNoise, write_cell_noise_predictions  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path)
    parser.add_argument("--seed", type=int, default=CellNoise.seed)
    parser.add_argument("--cells", type=int, default=CellNoise.cells)
    parser.add_argument("--cell-flip", type=float, default=CellNoise.cell_flip_probability)
    parser.add_argument("--pixel-flip", type=float, default=CellNoise.pixel_flip_probability)
    args = parser.parse_args(argv)
    dataset = datasets.open(args.data)
    if dataset.num_classes is None:
        parser.error(f"{args.data}: no classes.json: the class count is unknown")
    noise = CellNoise(args.seed, args.cells, args.cell_flip, args.pixel_flip)
    print(json.dumps(write_cell_noise_predictions(dataset, noise, dataset.num_classes)))


if __name__ == "__main__":
    main()
