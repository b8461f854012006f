"""The base of every error that is the user's input, not a bug: `neds-slam` prints these as one line,
`neds-slam: error: <file or key>: <what is wrong>`, and exits 2 (a traceback is for bugs, or `--debug`).

Each layer keeps its own subclass (ConfigError, DatasetError, ExportError, ...), so a library caller can
catch one kind, or all of them as `UserError`.
"""

from __future__ import annotations

import reprlib


class UserError(Exception):
    """Bad input: a file, a config key, an argument, an output folder. The message names it first."""


class DeviceError(UserError, ValueError):
    """The requested device does not exist on this machine."""


class RunFolderError(UserError):
    """The run folder cannot be used as asked (it holds something that would be overwritten, or a resume
    does not match it)."""


def yaml_error_text(error: Exception) -> str:
    """A PyYAML parse error in one line, what is wrong and where (its own text spans several lines)."""
    mark = getattr(error, "problem_mark", None)
    problem = getattr(error, "problem", None) or (str(error).splitlines() or ["unreadable"])[0]
    return f"{problem} at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else problem


_BRIEF = reprlib.Repr()
_BRIEF.maxstring, _BRIEF.maxother, _BRIEF.maxlist, _BRIEF.maxdict, _BRIEF.maxlevel = 60, 60, 6, 6, 3


def brief(value: object) -> str:
    """`repr(value)` cut to about a line (a value pasted into an error message must not be a megabyte)."""
    return _BRIEF.repr(value)


class OutputError(UserError):
    """An output a command would write conflicts with what is there: a file it did not create, one of its
    own inputs, or a folder holding other work (see neds_slam/common/outputs.py)."""
