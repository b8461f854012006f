"""The one timing helper of the benchmarks: warm-up calls, timed repeats, their median and spread.

    from toolkit.timing import measure
    timing = measure(fn, device, warmup=5, repeats=30)
    print(f"{timing.median_ms:.3f} ms ({timing.min_ms:.3f}-{timing.max_ms:.3f})")

On a CUDA device each call is timed by two CUDA events around it (what the GPU spent between the host
issuing the call and its last kernel finishing, without the host's wait for the end); on the CPU by
`time.perf_counter`. `wall_clock=True` times host wall time instead on either device (synchronised before
and after each call), for benchmarks that subtract host-side times from it.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass
from typing import Any, Callable

import torch


@dataclass(frozen=True)
class Timing:
    """Milliseconds of the timed calls of one measurement (warm-up calls excluded)."""

    samples_ms: tuple[float, ...]

    @property
    def median_ms(self) -> float:
        return statistics.median(self.samples_ms)

    @property
    def min_ms(self) -> float:
        return min(self.samples_ms)

    @property
    def max_ms(self) -> float:
        return max(self.samples_ms)

    @property
    def quartiles_ms(self) -> tuple[float, float]:
        """(first, third) quartile; both the single sample when there is one."""
        if len(self.samples_ms) == 1:
            return self.samples_ms[0], self.samples_ms[0]
        q1, _, q3 = statistics.quantiles(self.samples_ms, n=4, method="inclusive")
        return q1, q3

    def row(self, prefix: str = "") -> dict[str, float | int]:
        """The numbers as flat result-row keys: `<prefix>median_ms`, `_min_ms`, `_max_ms`, `_repeats`."""
        return {f"{prefix}median_ms": self.median_ms, f"{prefix}min_ms": self.min_ms,
                f"{prefix}max_ms": self.max_ms, f"{prefix}repeats": len(self.samples_ms)}


def synchronise(device: torch.device | str) -> None:
    """Waits for the device's queued work (a no-op on the CPU)."""
    device = torch.device(device)
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def timer(device: torch.device | str, *, wall_clock: bool = False,
          clock: Callable[[], float] = time.perf_counter) -> Callable[[Callable[[], Any]], float]:
    """A function that calls fn() once and returns its milliseconds.

    Args:
        device: where fn's work runs; CUDA events time it on a CUDA device (unless wall_clock).
        wall_clock: time host wall time, synchronising the device before and after the call.
        clock: seconds now (perf_counter; a test passes a scripted clock). Not used by CUDA events.
    """
    device = torch.device(device)
    if device.type == "cuda" and not wall_clock:
        def timed(fn):
            start, end = torch.cuda.Event(enable_timing=True), torch.cuda.Event(enable_timing=True)
            start.record()
            fn()
            end.record()
            end.synchronize()
            return start.elapsed_time(end)
    else:
        def timed(fn):
            synchronise(device)
            start = clock()
            fn()
            synchronise(device)
            return (clock() - start) * 1e3
    return timed


def measure(fn: Callable[[], Any], device: torch.device | str, *, warmup: int = 5, repeats: int = 30,
            wall_clock: bool = False, clock: Callable[[], float] = time.perf_counter) -> Timing:
    """Calls fn() `warmup` times untimed (compilation, allocator, caches), then `repeats` times timed.

    Args:
        fn: the work to time; its result is ignored.
        device: where the work runs (see :func:`timer`).
        warmup: untimed calls first.
        repeats: timed calls (at least one).
        wall_clock, clock: as for :func:`timer`.
    """
    if repeats < 1:
        raise ValueError(f"repeats: expected at least 1, got {repeats}")
    if warmup < 0:
        raise ValueError(f"warmup: expected at least 0, got {warmup}")
    for _ in range(warmup):
        fn()
    timed = timer(device, wall_clock=wall_clock, clock=clock)
    return Timing(tuple(timed(fn) for _ in range(repeats)))


def per_call_us(fn: Callable[[], Any], device: torch.device | str, *, warmup: int = 10, iterations: int = 200,
                clock: Callable[[], float] = time.perf_counter) -> float:
    """Mean host wall microseconds per call of `iterations` back-to-back calls (synchronised once before and
    once after, after `warmup` calls): the throughput of calls too small for one call's timer to resolve."""
    for _ in range(warmup):
        fn()
    synchronise(device)
    start = clock()
    for _ in range(iterations):
        fn()
    synchronise(device)
    return (clock() - start) / iterations * 1e6
