"""Ctrl-C during a run, deferred to the end of the frame, so the state a checkpoint saves is exact.

A KeyboardInterrupt raised in the middle of a frame can land between two steps that must go together (the
map's tensors compacted one after another, a pose recorded but not yet mapped); a checkpoint of that state
would load and be silently wrong. `DeferredInterrupt` turns the first Ctrl-C into a request the loop reads
at its next frame boundary; a second Ctrl-C stops at once, without a checkpoint.
"""

from __future__ import annotations

import signal
import threading


class DeferredInterrupt:
    """Context manager: within it, the first SIGINT sets `requested` instead of raising (main thread only,
    and not where SIGINT is ignored; elsewhere it does nothing and Ctrl-C behaves as usual)."""

    def __init__(self) -> None:
        self.requested = False
        self._previous = None

    def __enter__(self) -> "DeferredInterrupt":
        # Not where SIGINT is ignored (a background job, nohup): the process's choice stands.
        if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None

    def _handle(self, signum, frame) -> None:
        if self.requested:  # the second Ctrl-C: the user does not want to wait for the frame to end
            raise KeyboardInterrupt
        self.requested = True
        print("\ninterrupted: stopping after this frame and saving a checkpoint (Ctrl-C again to stop now)",
              flush=True)


class Terminated(BaseException):
    """SIGTERM arrived (`kill PID`, a job scheduler's time limit). A BaseException, like KeyboardInterrupt,
    so no `except Exception` swallows it; a run stopped by it between frames checkpoints as on Ctrl-C."""


class TerminateRaises:
    """Context manager: within it, SIGTERM raises `Terminated` in the main thread (instead of ending the
    process without a word), so the command can say so and clean up; elsewhere, and where SIGTERM is
    ignored, it does nothing."""

    def __init__(self) -> None:
        self._previous = None

    def __enter__(self) -> "TerminateRaises":
        if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
            self._previous = signal.signal(signal.SIGTERM, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)
            self._previous = None

    @staticmethod
    def _handle(signum, frame) -> None:
        raise Terminated
