"""`neds-slam ablate TABLE`: the paper's ablation rows as independent runs, and their markdown table."""

from __future__ import annotations

import argparse
from pathlib import Path

from neds_slam.commands.options import name_or_path_option, path_option  # every path option: an empty one is refused
from neds_slam.commands.options import check_options
from neds_slam.commands.run import parse_frames, pick_device
from neds_slam.common.value_range import WORKERS


def register(subparsers) -> None:
    """Add the `ablate` sub-command."""
    from neds_slam.sweeps.ablation import TABLES

    parser = subparsers.add_parser("ablate", help="run an ablation table's rows and write its markdown table",
                                   description=__doc__)
    parser.add_argument("table", choices=sorted(TABLES), help="scff: the paper's Table 6 (noisy head, simulated features); vcvp: its Table 5 "
                        "(Base, VCVP_w5/w10 A/B/C, RCVP); vcvp_theta: VCVP_w10 C at 5-20 degrees")
    parser.add_argument("--data", type=path_option, required=True, help="dataset folder (the synthetic room for scff; the room or its --kinect sequence for vcvp)")
    parser.add_argument("--out", type=path_option, required=True, help="folder for the rows' run folders and the table")
    parser.add_argument("--config", type=name_or_path_option, default="synthetic", help="base preset or YAML file the rows override")
    parser.add_argument("--workers", type=int, default=1, help="rows run in this many processes at once")
    parser.add_argument("--frames", type=parse_frames, default=None, metavar="A:B:S", help="frame range for every row")
    parser.add_argument("--device", default=None, help="cpu or cuda[:N] (default: cuda when available)")
    parser.add_argument("--overwrite", action="store_true",
                        help="run every row again (default: reuse completed rows of the same config, continue others), "
                             "or write into a non-empty --out that is not an ablation's")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from neds_slam.sweeps.ablation import run_table

    check_options(args, {"--workers": WORKERS})

    extra: dict = {"run": {"progress": False}}
    if args.frames is not None:
        extra["dataset"] = {k: v for k, v in zip(("start", "stop", "stride"), args.frames) if v is not None}
    path, text = run_table(args.table, args.data, args.out, base=args.config, device=str(pick_device(args.device)),
                           workers=args.workers, extra=extra, overwrite=args.overwrite)
    print(text)
    print(f"wrote {path}")
    return 0
