"""The one message for a key a file or config does not know: configs, camera.yaml and sweep specs refuse
unknown keys alike, naming the key, the close match where there is one, and the keys known there (a
misspelt `colr:` in camera.yaml was dropped silently, and the colour camera not applied)."""

from __future__ import annotations

import difflib
from typing import Iterable


def close_match(key: object, known: Iterable[str]) -> str | None:
    """The known key `key` is most likely a misspelling of (difflib), or None."""
    matches = difflib.get_close_matches(str(key), list(known), n=1, cutoff=0.6)
    return matches[0] if matches else None


def unknown_key(key: object, known: Iterable[str], *, shown: str | None = None, known_at: str = "") -> str:
    """"unknown key 'colr' (did you mean 'color'? known: color, cx, ...)".

    Args:
        key: the key as given (what is matched against `known`).
        known: the keys accepted there.
        shown: how the message names the key (a dotted path); default `key` itself.
        known_at: where the known keys are (" at tracking"), shown after "known".
    """
    known = sorted(str(k) for k in known)
    match = close_match(key, known)
    hint = f"did you mean {match!r}? " if match else ""
    return f"unknown key {shown if shown is not None else str(key)!r} ({hint}known{known_at}: {', '.join(known)})"
