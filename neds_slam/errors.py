"""The base of every error that is the user's input, not a bug: `neds-slam` prints these as one line,
`neds-slam: error: <file or key>: <what is wrong>`, and exits 2 (a traceback is for bugs, or `--debug`).

Each layer keeps its own subclass (ConfigError, DatasetError, ExportError, ...), so a library caller can
catch one kind, or all of them as `UserError`.
"""

from __future__ import annotations


class UserError(Exception):
    """Bad input: a file, a config key, an argument, an output folder. The message names it first."""


class DeviceError(UserError, ValueError):
    """The requested device does not exist on this machine."""


class RunFolderError(UserError):
    """The run folder cannot be used as asked (it holds something that would be overwritten, or a resume
    does not match it)."""
