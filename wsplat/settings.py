"""Renderer settings: which compositing kernels run, how many threads share a CPU render, and how
kernel launches are filled.

    import wsplat
    wsplat.configure(composite="simple", cpu_threads=4)       # from now on
    with wsplat.settings.overridden(composite="simple"):      # for a block
        ...

Unset values fall back to the environment variables WSPLAT_COMPOSITE, WSPLAT_CPU_THREADS and
WSPLAT_LAUNCH, read when a render first needs them (so that a worker process can be steered before it
renders), then to the defaults: the device's compositing variant, one thread per core up to 8, and the
automatic launch path. Settings are process-wide; a bad value is refused when given, or for the
environment at the first render, naming the variable.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass, replace

from . import launcher
from .variants import COMPOSITE_ALIASES, COMPOSITE_VARIANTS

DEFAULT_MAX_CPU_THREADS = 8


@dataclass(frozen=True)
class Settings:
    """Attributes:
        composite: the compositing variant (one of variants.COMPOSITE_VARIANTS, or the alias 'warp' for
            'culled'), or None for each device's default ('culled' on CUDA, 'simple' on the CPU).
        cpu_threads: threads that composite one CPU render together (each Warp CPU kernel runs on one
            thread), or None for one per core up to DEFAULT_MAX_CPU_THREADS.
        launch: how launches are filled (launcher.PATHS): 'packed' (Warp internals, checked per
            version in warp_internals.py), 'public' (Warp's public API only), or None for the automatic
            choice (packed on a Warp version it was checked on, else public). Same images either way.
    """

    composite: str | None = None
    cpu_threads: int | None = None
    launch: str | None = None

    def __post_init__(self) -> None:
        if self.composite in COMPOSITE_ALIASES:
            object.__setattr__(self, "composite", COMPOSITE_ALIASES[self.composite])
        if self.composite is not None and self.composite not in COMPOSITE_VARIANTS:
            raise ValueError(f"composite: unknown compositing variant {self.composite!r}; one of "
                             f"{list(COMPOSITE_VARIANTS)} (or None for the device's default)")
        if self.launch is not None and self.launch not in launcher.PATHS:
            raise ValueError(f"launch: unknown launch path {self.launch!r}; one of {list(launcher.PATHS)} "
                             "(or None for the automatic choice)")
        if self.cpu_threads is not None and (not isinstance(self.cpu_threads, int) or self.cpu_threads < 1):
            raise ValueError(f"cpu_threads must be a positive int (or None), got {self.cpu_threads!r}")

    @property
    def resolved_cpu_threads(self) -> int:
        return self.cpu_threads or max(1, min(os.cpu_count() or 1, DEFAULT_MAX_CPU_THREADS))


def from_environment(environ=os.environ) -> Settings:
    """Settings from WSPLAT_COMPOSITE, WSPLAT_CPU_THREADS and WSPLAT_LAUNCH (unset or empty: None); a bad
    value is a ValueError naming the variable."""
    composite = environ.get("WSPLAT_COMPOSITE") or None
    threads_text = environ.get("WSPLAT_CPU_THREADS") or None
    launch = environ.get("WSPLAT_LAUNCH") or None
    for variable, keyword, value in (("WSPLAT_COMPOSITE", "composite", composite), ("WSPLAT_LAUNCH", "launch", launch)):
        try:
            Settings(**{keyword: value})
        except ValueError as error:
            raise ValueError(f"{variable}: {error}") from None
    try:
        return Settings(composite, None if threads_text is None else int(threads_text), launch)
    except ValueError:
        raise ValueError(f"WSPLAT_CPU_THREADS must be a positive integer, got {threads_text!r}") from None


def _apply(settings: Settings) -> Settings:
    """Makes `settings` the current ones; the launcher follows their launch path (ValueError naming the
    setting where this Warp cannot take it)."""
    global _configured
    try:
        launcher.select_path(settings.launch)
    except ValueError as error:
        raise ValueError(f"launch: {error}") from None
    _configured = settings
    return settings


_configured: Settings | None = None


def current() -> Settings:
    """The settings renders use now: those configured, else the environment's (read once, here)."""
    if _configured is None:
        try:
            return _apply(from_environment())
        except ValueError as error:
            if str(error).startswith("launch:"):  # a valid name this Warp cannot take
                raise ValueError(f"WSPLAT_LAUNCH: {error}") from None
            raise
    return _configured


_UNCHANGED = object()


def configure(*, composite=_UNCHANGED, cpu_threads=_UNCHANGED, launch=_UNCHANGED) -> Settings:
    """Changes the given settings for every later render (None restores a setting's default) and returns
    the previous settings. ValueError naming the setting for a bad value."""
    previous = current()
    changes = {name: value for name, value in dict(composite=composite, cpu_threads=cpu_threads,
                                                   launch=launch).items() if value is not _UNCHANGED}
    _apply(replace(previous, **changes))
    return previous


@contextlib.contextmanager
def overridden(**changes):
    """configure(**changes) for the block, restoring the settings before it afterwards."""
    previous = configure(**changes)
    try:
        yield current()
    finally:
        _apply(previous)
