"""Shared fixtures: every device test runs on the CPU and, where CUDA exists, on cuda:0."""

import pytest
import torch

DEVICES = ["cpu", pytest.param("cuda:0", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device"))]


@pytest.fixture(params=DEVICES)
def device(request) -> torch.device:
    """The torch device a test runs on."""
    return torch.device(request.param)
