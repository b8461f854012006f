"""The command line's error machinery: SIGTERM is one line and exit 143, as Ctrl-C is one line and 130."""

from __future__ import annotations

import os
import signal
import sys

import pytest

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


def _import_failing(monkeypatch, command: str, error: ImportError):
    """Makes importing neds_slam.commands.<command> raise `error`; the other commands import as usual."""
    import importlib

    real = importlib.import_module

    def import_module(name, *args, **kwargs):
        if name == f"neds_slam.commands.{command}":
            raise error
        return real(name, *args, **kwargs)

    monkeypatch.setattr(importlib, "import_module", import_module)


def test_a_missing_optional_dependency_makes_its_command_unavailable(monkeypatch, capsys):
    """Without usd-core (`pxr`) the export command still parses and says in one line why it can't run."""
    from neds_slam.cli import build_parser

    _import_failing(monkeypatch, "export", ModuleNotFoundError("No module named 'pxr'", name="pxr"))
    args = build_parser().parse_args(["export", "anything"])
    assert args.func(args) == 2
    assert "neds-slam export: unavailable on this machine: No module named 'pxr'" in capsys.readouterr().err


@pytest.mark.parametrize("error", [
    ImportError("cannot import name 'write_usd' from 'neds_slam.export'", name="neds_slam.export"),
    ModuleNotFoundError("No module named 'numpyy'", name="numpyy"),
    ImportError("libfoo.so: cannot open shared object file"),
])
def test_an_import_error_of_our_own_code_is_a_bug_with_its_traceback(monkeypatch, error):
    """An ImportError that is not a missing optional dependency (a broken import inside neds_slam, a
    misspelt module, a failing library without a name) is not reported as 'unavailable': it reaches
    the caller with its traceback."""
    from neds_slam.cli import build_parser

    _import_failing(monkeypatch, "export", error)
    with pytest.raises(ImportError) as raised:
        build_parser()
    assert raised.value is error


@pytest.mark.parametrize("error", [
    MemoryError("Unable to allocate 10.0 GiB for an array with shape (5, 16384, 16384) and data type float64"),
    RuntimeError("[enforce fail at alloc_cpu.cpp:127] err == 0. DefaultCPUAllocator: can't allocate memory: you "
                 "tried to allocate 6442450944 bytes. Error code 12 (Cannot allocate memory)"),
])
def test_memory_running_out_is_one_line_not_a_traceback(capsys, error):
    """Sizes each within range can still exhaust the machine (numpy's MemoryError, torch's allocator): that was
    a traceback; it is one line with the allocator's words and what to try, exit 2."""
    def allocate():
        raise error

    assert run_guarded(allocate) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("neds-slam: error: out of memory: "), lines
    assert ("10.0 GiB" in lines[0] or "6442450944 bytes" in lines[0]) and "alloc_cpu.cpp" not in lines[0]


def test_another_runtime_error_is_still_a_bug_with_its_traceback():
    """Only an allocation failure becomes one line: any other RuntimeError keeps its traceback."""
    def broken():
        raise RuntimeError("shapes [3] and [4] do not match")

    with pytest.raises(RuntimeError, match="do not match"):
        run_guarded(broken)


def test_an_installed_optional_library_that_fails_to_load_makes_its_command_unavailable(monkeypatch, tmp_path,
                                                                                       capsys):
    """usd-core installed without its shared libraries raises an ImportError without a module name from inside
    pxr: that was a traceback for export (and render); raised inside the optional package, it now makes
    the command 'unavailable' in one line, while the same nameless error from neds_slam stays a bug."""
    import importlib

    from neds_slam.cli import build_parser, is_missing_optional_dependency

    (tmp_path / "pxr").mkdir()
    (tmp_path / "pxr" / "__init__.py").write_text("raise ImportError('libusd_ms.so: cannot open shared object file')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "pxr", raising=False)
    real = importlib.import_module

    def import_module(name, *args, **kwargs):
        if name == "neds_slam.commands.export":
            return real("pxr")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(importlib, "import_module", import_module)
    args = build_parser().parse_args(["export", "anything"])
    assert args.func(args) == 2
    assert "neds-slam export: unavailable on this machine: libusd_ms.so" in capsys.readouterr().err
    try:
        raise ImportError("libfoo.so: cannot open shared object file")
    except ImportError as ours:
        assert not is_missing_optional_dependency(ours)
