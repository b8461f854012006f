"""The range of every numeric option of the commands, checked before a command reads or writes anything.

argparse checks that `--sigma-k` is a float; `nan`, `-1` and `inf` are floats too, and went on to write NaN
scales, all-black renders and tracebacks. Each command lists its options' ranges and calls
`check_options` first; a value outside is one line, `--sigma-k: nan is out of range; allowed: (0, inf)`.
"""

from __future__ import annotations

import argparse

from neds_slam.common.errors import UserError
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
