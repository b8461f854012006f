"""The range of every numeric option of the commands, checked before a command reads or writes anything.

argparse checks that `--sigma-k` is a float; `nan`, `-1` and `inf` are floats too, and went on to write NaN
scales, all-black renders and tracebacks. Each command lists its options' ranges and calls
`check_options` first; a value outside is one line, `--sigma-k: nan is out of range; allowed: (0, inf)`.
`pick_device` is the one check of `--device` (run, ablate, sweep, render): a device the machine lacks is one
line before anything is read.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from neds_slam.common.errors import DeviceError, UserError
from neds_slam.common.value_range import Range, out_of_range


class OptionError(UserError, ValueError):
    """A command-line option's value outside its range; the message names the option."""


def check_options(args: argparse.Namespace, ranges: dict[str, Range]) -> None:
    """Raise an OptionError for the first option (by its flag, e.g. "--orbit-radius") of `ranges` whose
    value in `args` lies outside its range; options left unset (None) are not checked."""
    for flag, allowed in ranges.items():
        value = getattr(args, flag.lstrip("-").replace("-", "_"))
        problem = None if value is None else out_of_range(flag, value, allowed)
        if problem:
            raise OptionError(problem)


def pick_device(name: str | None) -> torch.device:
    """The requested device, or CUDA when available, else the CPU.

    Raises:
        DeviceError: an empty name, a name torch does not know, CUDA on a machine without it, or a GPU
            index beyond the machine's (checked before anything is created).
    """
    if name is None:
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if not name.strip():  # an unset variable: not a silent choice of the default device
        raise DeviceError("--device: empty (an unset variable?); give cpu, cuda or cuda:N, or leave the option out")
    try:
        device = torch.device(name)
    except RuntimeError:
        raise DeviceError(f"--device: unknown device {name!r} (expected cpu, cuda or cuda:N)") from None
    if device.type not in ("cpu", "cuda"):
        raise DeviceError(f"--device: {name!r} is not supported (expected cpu, cuda or cuda:N)")
    if device.type == "cuda":
        if not torch.cuda.is_available():
            reason = "torch is a CPU-only build" if torch.version.cuda is None else "no GPU or driver found"
            raise DeviceError(f"--device: no CUDA device on this machine ({reason}); use --device cpu")
        count = torch.cuda.device_count()
        if device.index is not None and device.index >= count:
            raise DeviceError(f"--device: {name!r} does not exist; this machine has {count} CUDA device(s)")
    return device


def path_option(text: str) -> Path:
    """The argparse `type` of every file or folder option and argument: a non-empty path. An empty one
    (`--out ''`, an unset shell variable) silently meant the current folder."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"an empty path ({text!r}: an unset variable?); give a file or folder")
    return Path(text)


def name_or_path_option(text: str) -> str:
    """The argparse `type` of an option that takes a preset's name or a file (`--config`, a sweep's spec):
    non-empty text, kept as given."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"empty ({text!r}: an unset variable?); give a preset name or a file")
    return text
