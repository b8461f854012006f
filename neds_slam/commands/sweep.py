"""`neds-slam sweep SPEC.yaml --out DIR`: every dataset x configuration of a spec as runs, on local workers
or a Ray cluster, resumable, with DIR/summary.md, summary.csv and summary.png."""

from __future__ import annotations

import argparse
from pathlib import Path

from neds_slam.commands.options import name_or_path_option, path_option  # every path option: an empty one is refused

SHIPPED_DIR = Path(__file__).resolve().parents[1] / "configs" / "sweeps"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `sweep` sub-command."""
    parser = subparsers.add_parser("sweep", help="run every dataset x configuration of a sweep spec",
                                   description=__doc__)
    shipped = ", ".join(sorted(p.stem for p in SHIPPED_DIR.glob("*.yaml")))
    parser.add_argument("spec", type=name_or_path_option, help=f"the sweep spec (YAML), or a shipped one by name ({shipped})")
    parser.add_argument("--out", type=path_option, required=True, help="folder for the run folders and the summary")
    parser.add_argument("--workers", type=int, default=1,
                        help="local worker processes (default 1); with several GPUs visible, runs go round-robin to them")
    parser.add_argument("--ray", metavar="ADDRESS", default=None,
                        help="submit each run as a task to an existing Ray cluster: 'auto' or its address (needs ray)")
    parser.add_argument("--device", default=None, help="cpu or cuda[:N] for local workers (default: every GPU, else cpu)")
    parser.add_argument("--retry-failed", action="store_true", help="run the runs that failed before again")
    parser.add_argument("--no-progress", action="store_true", help="no bar over the sweep (the per-run lines stay)")
    parser.add_argument("--overwrite", action="store_true",
                        help="write the sweep into a non-empty --out that is not a sweep's folder")
    parser.set_defaults(func=run)


def spec_path(text: str) -> Path:
    """A spec file, or the shipped spec of that name (neds_slam/configs/sweeps/NAME.yaml)."""
    path = Path(text)
    if not path.exists() and "/" not in text and not text.endswith((".yaml", ".yml")):
        shipped = SHIPPED_DIR / f"{text}.yaml"
        if shipped.is_file():
            return shipped
    return path


def run(args: argparse.Namespace) -> int:
    from neds_slam.commands.options import check_options
    from neds_slam.commands.run import pick_device
    from neds_slam.common.value_range import WORKERS
    from neds_slam.common.errors import UserError
    from neds_slam.sweeps.backends import LocalBackend, RayBackend
    from neds_slam.sweeps.runner import run_sweep

    if args.ray is not None and args.workers != 1:
        raise UserError("--workers and --ray: choose one (Ray places the runs on its cluster itself)")
    check_options(args, {"--workers": WORKERS})
    if args.out.exists() and not args.out.is_dir():  # as render, synth and ablate say it
        raise UserError(f"{args.out}: exists and is not a folder; choose another --out")
    if args.ray is None:
        device = str(pick_device(args.device)) if args.device is not None else None  # checked before anything runs

        def backend():
            return LocalBackend(args.workers, device)
    else:
        def backend():
            return RayBackend(args.ray)
    result = run_sweep(spec_path(args.spec), args.out, backend, retry_failed=args.retry_failed,
                       progress=not args.no_progress, overwrite=args.overwrite)
    done = sum(row.status == "done" for row in result.rows)
    print(f"sweep: {done}/{len(result.rows)} runs done, {len(result.failed)} failed; "
          f"summary in {', '.join(str(p) for p in result.summary_files)}")
    return 0 if not result.failed else 1
