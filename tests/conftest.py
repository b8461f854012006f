"""Shared fixtures: every device test runs on the CPU and, where CUDA exists, on cuda:0."""

import pytest
import torch

DEVICES = ["cpu", pytest.param("cuda:0", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device"))]


@pytest.fixture(params=DEVICES)
def device(request) -> torch.device:
    """The torch device a test runs on."""
    return torch.device(request.param)


@pytest.fixture
def wsplat_settings():
    """wsplat.configure for one test: call it with the settings to change; the settings before the test
    are restored after it."""
    from wsplat import settings

    previous = settings.current()
    yield settings.configure
    settings.configure(composite=previous.composite, cpu_threads=previous.cpu_threads, launch=previous.launch)
