"""The `neds-slam` command line: one sub-command per module in neds_slam/commands/."""

from __future__ import annotations

import argparse
import importlib
import sys

# Each module defines `register(subparsers)`, which adds its parser and sets `func(args) -> int`.
COMMAND_MODULES = ("synth", "run", "export", "render", "ablate")


def _register_unavailable(subparsers, name: str, error: ImportError) -> None:
    """A sub-command whose module can't be imported here (a missing optional dependency, e.g. usd-core
    on a bare GPU machine) still parses, and says why it can't run instead of breaking every command."""
    parser = subparsers.add_parser(name, help=f"(unavailable: {error})", add_help=False)
    parser.add_argument("rest", nargs=argparse.REMAINDER)

    def unavailable(_args) -> int:
        print(f"neds-slam {name}: unavailable on this machine: {error}", file=sys.stderr)
        return 2

    parser.set_defaults(func=unavailable)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command registered."""
    parser = argparse.ArgumentParser(prog="neds-slam", description="Dense semantic RGB-D SLAM on Gaussian splatting.")
    subparsers = parser.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"neds_slam.commands.{name}")
        except ImportError as error:
            _register_unavailable(subparsers, name, error)
            continue
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit code."""
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
