"""The command line's error machinery: SIGTERM is one line and exit 143, as Ctrl-C is one line and 130."""

from __future__ import annotations

import os
import signal

from neds_slam.cli import run_guarded


def test_sigterm_is_one_line_and_exit_143(capsys):
    """`kill PID` ended a command without a word; now it says so (and a run checkpoints between frames)."""
    def killed():
        os.kill(os.getpid(), signal.SIGTERM)
        raise AssertionError("SIGTERM did not stop the command")

    # As in a fresh process (a library started earlier in this one, Ray, may have put its own handler in).
    previous = signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        assert run_guarded(killed) == 143
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the handler lives only as long as the command
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert capsys.readouterr().err == "neds-slam: terminated (SIGTERM)\n"


def test_ctrl_c_is_one_line_and_exit_130(capsys):
    """KeyboardInterrupt keeps its one line."""
    def interrupted():
        raise KeyboardInterrupt

    assert run_guarded(interrupted) == 130
    assert capsys.readouterr().err == "neds-slam: interrupted\n"
