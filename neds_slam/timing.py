"""Wall-clock timing of device work: one clock for the run loop, the warm-up and the semantic path."""

from __future__ import annotations

import time

import torch


def synchronized_now(device: torch.device) -> float:
    """Wall-clock seconds after the device has finished its queued work (one sync per timed block)."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)
    return time.perf_counter()
