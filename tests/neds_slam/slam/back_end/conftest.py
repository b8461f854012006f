"""Fixtures of the back end's tests."""

import builtins

import pytest


@pytest.fixture
def without_gtsam(monkeypatch):
    """`import gtsam` fails for the test, as on a machine without the `loops` extra."""
    real_import = builtins.__import__

    def no_gtsam(name, *args, **kwargs):
        if name == "gtsam":
            raise ImportError("No module named 'gtsam'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_gtsam)
