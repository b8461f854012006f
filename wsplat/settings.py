"""Renderer settings: which compositing kernels run, and how many threads share a CPU render.

    import wsplat
    wsplat.configure(composite="simple", cpu_threads=4)       # from now on
    with wsplat.settings.overridden(composite="simple"):      # for a block
        ...

Unset values fall back to the environment variables WSPLAT_COMPOSITE and WSPLAT_CPU_THREADS, read when a
render first needs them (so that a worker process can be steered before it renders), then to the
defaults: the device's compositing variant, and one thread per core up to 8. Settings are process-wide;
a bad value is refused when given, or for the environment at the first render, naming the variable.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass, replace

from .variants import COMPOSITE_VARIANTS

DEFAULT_MAX_CPU_THREADS = 8


@dataclass(frozen=True)
class Settings:
    """Attributes:
        composite: the compositing variant (one of variants.COMPOSITE_VARIANTS), or None for each
            device's default ('warp' on CUDA, 'simple' on the CPU).
        cpu_threads: threads that composite one CPU render together (each Warp CPU kernel runs on one
            thread), or None for one per core up to DEFAULT_MAX_CPU_THREADS.
    """

    composite: str | None = None
    cpu_threads: int | None = None

    def __post_init__(self) -> None:
        if self.composite is not None and self.composite not in COMPOSITE_VARIANTS:
            raise ValueError(f"composite: unknown compositing variant {self.composite!r}; one of "
                             f"{list(COMPOSITE_VARIANTS)} (or None for the device's default)")
        if self.cpu_threads is not None and (not isinstance(self.cpu_threads, int) or self.cpu_threads < 1):
            raise ValueError(f"cpu_threads must be a positive int (or None), got {self.cpu_threads!r}")

    @property
    def resolved_cpu_threads(self) -> int:
        return self.cpu_threads or max(1, min(os.cpu_count() or 1, DEFAULT_MAX_CPU_THREADS))


def from_environment(environ=os.environ) -> Settings:
    """Settings from WSPLAT_COMPOSITE and WSPLAT_CPU_THREADS (unset or empty: None); a bad value is a
    ValueError naming the variable."""
    composite = environ.get("WSPLAT_COMPOSITE") or None
    threads_text = environ.get("WSPLAT_CPU_THREADS") or None
    try:
        Settings(composite=composite)
    except ValueError as error:
        raise ValueError(f"WSPLAT_COMPOSITE: {error}") from None
    try:
        return Settings(composite, None if threads_text is None else int(threads_text))
    except ValueError:
        raise ValueError(f"WSPLAT_CPU_THREADS must be a positive integer, got {threads_text!r}") from None


_configured: Settings | None = None


def current() -> Settings:
    """The settings renders use now: those configured, else the environment's (read once, here)."""
    global _configured
    if _configured is None:
        _configured = from_environment()
    return _configured


_UNCHANGED = object()


def configure(*, composite=_UNCHANGED, cpu_threads=_UNCHANGED) -> Settings:
    """Changes the given settings for every later render (None restores a setting's default) and returns
    the previous settings. ValueError naming the setting for a bad value."""
    global _configured
    previous = current()
    changes = {name: value for name, value in dict(composite=composite, cpu_threads=cpu_threads).items()
               if value is not _UNCHANGED}
    _configured = replace(previous, **changes)
    return previous


@contextlib.contextmanager
def overridden(**changes):
    """configure(**changes) for the block, restoring the settings before it afterwards."""
    global _configured
    previous = configure(**changes)
    try:
        yield current()
    finally:
        _configured = previous
