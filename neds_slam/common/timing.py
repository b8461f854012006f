"""Wall-clock timing of device work: one clock for the run loop, the warm-up and the semantic path, and the
run's accumulated `Timers`."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import torch


def synchronized_now(device: torch.device) -> float:
    """Wall-clock seconds after the calling thread's current stream has finished its queued work (one sync
    per timed block). The stream, not the whole device: in the concurrent mode the tracking thread's
    timer must not wait for the mapping thread's work (that would serialise the two again)."""
    if device.type == "cuda":
        torch.cuda.current_stream(device).synchronize()
    return time.perf_counter()


@dataclass
class Timers:
    """Accumulated wall-clock seconds and iteration counts (device-synchronised per frame)."""

    tracking_s: float = 0.0
    #: Tracking iterations at both levels; `tracking_coarse_iterations` of them on the coarse frame
    #: (coarse-to-fine tracking), which cost about a quarter of a full-resolution one each.
    tracking_iterations: int = 0
    tracking_coarse_iterations: int = 0
    mapping_s: float = 0.0
    mapping_iterations: int = 0
    loop_s: float = 0.0
    frames: int = 0
    refine_s: float = 0.0
    warmup_s: float = 0.0
    #: The semantic 2D path (head, features, codes, SCFF training), outside the mapping time.
    semantic_s: float = 0.0
    #: View-consistency pruning (VCVP / RCVP): its visibility passes' seconds (inside the mapping time),
    #: how many keyframes it checked the window for, and the outliers it found.
    view_check_s: float = 0.0
    view_checks: int = 0
    view_outliers: int = 0
    #: Parts of the mapping time that are not optimisation: the window's selection with its keyframes'
    #: copies from host memory, and densification.
    window_s: float = 0.0
    densify_s: float = 0.0
    #: Loop closure (`loops.enabled`): describing each keyframe, looking for and verifying loops, closing them.
    loop_closure_s: float = 0.0
    per_frame: list[dict] = field(default_factory=list)
    """One row per processed frame: position, tracking and mapping seconds and iterations, map size
    (the run folder's timings.csv)."""
