"""Errors raised by map export and import; each message names the file and, where one is at fault, the property."""

from __future__ import annotations

from neds_slam.common.errors import UserError


class ExportError(UserError, ValueError):
    """A map could not be written (or read back) in an exchange format."""


class PlyError(ExportError):
    """A PLY file is unreadable, truncated, lacks a required property or holds non-finite values."""
