"""The `neds-slam` command line: one sub-command per module in neds_slam/commands/."""

from __future__ import annotations

import argparse
import typing
import importlib
import sys
from typing import Callable

from neds_slam.common import locks
from neds_slam.common.errors import UserError
from neds_slam.common.interrupts import Terminated, TerminateRaises

# Each module defines `register(subparsers)`, which adds its parser and sets `func(args) -> int`.
COMMAND_MODULES = ("synth", "run", "export", "render", "ablate", "sweep", "view", "calibrate_color")

#: The top-level modules of dependencies a machine may lack (pyproject.toml's extras, and usd-core, which
#: has no wheel for some platforms): a sub-command whose import misses one of them is "unavailable".
OPTIONAL_MODULES = frozenset({"pxr", "viser", "ray", "gtsam", "transformers"})


def is_missing_optional_dependency(error: ImportError) -> bool:
    """Whether `error` says an optional dependency is not installed (or fails to load), rather than that
    neds_slam's own code imports something wrong, which is a bug and keeps its traceback."""
    if error.name is not None:
        return error.name.partition(".")[0] in OPTIONAL_MODULES
    # No name: a library that is installed but fails to load (usd-core without its shared libraries). It is
    # that dependency's failure when the error was raised inside its own package, not inside neds_slam.
    frame = error.__traceback__
    while frame is not None:
        if frame.tb_frame.f_globals.get("__name__", "").partition(".")[0] in OPTIONAL_MODULES:
            return True
        frame = frame.tb_next
    return False


def _register_unavailable(subparsers, name: str, error: ImportError) -> None:
    """A sub-command whose module can't be imported here (a missing optional dependency, e.g. usd-core
    on a bare GPU machine) still parses, and says why it can't run instead of breaking every command."""
    parser = subparsers.add_parser(name, help=f"(unavailable: {error})", add_help=False)
    parser.add_argument("rest", nargs=argparse.REMAINDER)

    def unavailable(_args) -> int:
        print(f"neds-slam {name}: unavailable on this machine: {error}", file=sys.stderr)
        return 2

    parser.set_defaults(func=unavailable)


class OneLineParser(argparse.ArgumentParser):
    """argparse with its errors as one line, `neds-slam: error: ...` (with the sub-command's name), as every
    other user error: argparse prints its whole usage block first. `--help` still shows the usage."""

    def error(self, message: str) -> typing.NoReturn:
        command = self.prog.removeprefix("neds-slam").strip()
        where = f"{command}: " if command else ""
        self.exit(2, f"neds-slam: error: {where}{message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command registered."""
    parser = OneLineParser(prog="neds-slam", description="Dense semantic RGB-D SLAM on Gaussian splatting.",
                                     epilog="--debug (anywhere on the line): show the traceback of every error.")
    subparsers = parser.add_subparsers(dest="command", required=True)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"neds_slam.commands.{name}")
        except ImportError as error:
            if not is_missing_optional_dependency(error):
                raise
            _register_unavailable(subparsers, name, error)
            continue
        module.register(subparsers)
    return parser


#: Anywhere on the command line: show the traceback of every error instead of one line.
DEBUG_FLAG = "--debug"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the process exit code.

    A user error (`neds_slam.common.errors.UserError`: a bad file, config key, argument or output folder) and a
    failing file operation (permission, missing file, full disk) print one line,
    `neds-slam: error: <file or key>: <what is wrong>`, and return 2; Ctrl-C returns 130 and SIGTERM 143,
    each with one line; anything else is a bug and keeps its traceback. `--debug`, anywhere on the line,
    shows the traceback of every error.
    """
    argv, debug = split_debug_flag(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    return run_guarded(lambda: args.func(args), debug=debug)


def split_debug_flag(argv: list[str]) -> tuple[list[str], bool]:
    """(argv without `--debug`, whether it was there)."""
    return [a for a in argv if a != DEBUG_FLAG], DEBUG_FLAG in argv


def run_guarded(body: Callable[[], int | None], *, debug: bool = False) -> int:
    """Call `body` and return its exit code, reporting user errors as one line (exit 2); see `main`."""
    try:
        # The outputs a command claims stay locked until it ends, however it ends (common/locks.py).
        with TerminateRaises(), locks.scope():
            return int(body() or 0)
    except (UserError, OSError) as error:
        if debug:
            raise
        print(f"neds-slam: error: {describe_error(error)}", file=sys.stderr)
        return 2
    except (MemoryError, RuntimeError) as error:
        # Memory runs out on sizes each within its range (a large image, map or sequence at once): the
        # machine's limit, not a bug, so one line; any other RuntimeError is a bug and keeps its traceback.
        if debug or not is_out_of_memory(error):
            raise
        print(f"neds-slam: error: out of memory: {describe_memory_error(error)}; try smaller images (--width, "
              "--height, --downscale), fewer frames or Gaussians, or another --device", file=sys.stderr)
        return 2
    except UnicodeDecodeError as error:
        # Every text file is read through neds_slam.common.text_files, which names it; this is the fallback for
        # one read elsewhere (a library's), still the user's file rather than a bug.
        if debug:
            raise
        print(f"neds-slam: error: a file is not UTF-8 text ({error.reason} at byte {error.start}); "
              "--debug shows which", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if debug:
            raise
        print("neds-slam: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        if debug:
            raise
        print("neds-slam: terminated (SIGTERM)", file=sys.stderr)
        return 143


#: What the allocators say when an allocation fails: torch's CPU one ("can't allocate memory"), its CUDA one
#: (torch.cuda.OutOfMemoryError: "CUDA out of memory"), Warp's ("Failed to allocate").
_OUT_OF_MEMORY_TEXTS = ("can't allocate memory", "out of memory", "failed to allocate")


def is_out_of_memory(error: BaseException) -> bool:
    """Whether `error` is an allocation that failed (numpy's MemoryError, torch's CPU or CUDA allocator)."""
    text = str(error).lower()
    return isinstance(error, MemoryError) or any(phrase in text for phrase in _OUT_OF_MEMORY_TEXTS)


def describe_memory_error(error: BaseException) -> str:
    """The allocator's own words, on one line and without its C++ source location."""
    text = " ".join(str(error).split())
    marker = text.lower().find("you tried to allocate")
    if marker >= 0:
        return text[marker:].split(". ")[0]
    return text or type(error).__name__


def describe_error(error: BaseException) -> str:
    """The one-line text of a user error: its message, or for an OSError `<file>: <reason>`."""
    if isinstance(error, OSError) and not isinstance(error, UserError) and error.filename is not None:
        return f"{error.filename}: {error.strerror or error}"
    return " ".join(str(error).split())  # one line, whatever the message held


if __name__ == "__main__":
    sys.exit(main())
