"""What the SLAM loop hands its report: a `FrameReport` after each frame (the progress bar, the viewer) and
a `RunResult` at the end (`report.finish_run`), so that the report reads these records and never the
`Slam` object itself."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import torch

from neds_slam.common.timing import Timers

if TYPE_CHECKING:  # pragma: no cover - typing only
    from neds_slam.slam.map.gaussian_map import GaussianMap
    from neds_slam.semantics.fusion import SemanticSystem


@dataclass(frozen=True)
class FrameReport:
    """What happened on one frame (for the progress bar and the log)."""

    position: int
    tracking_loss: float
    num_gaussians: int
    diverged: str | None = None
    skipped: str | None = None


@dataclass(frozen=True)
class RunResult:
    """The finished run as the report needs it: the map, the trajectory and what happened on the way.

    The lists alias the `Slam`'s own (no copies): a `RunResult` is read once, right after the run.

    Args:
        gmap: the final map.
        K: [3, 3] intrinsics in pixels, on the device the run used.
        semantics: the run's semantic system, or None without semantics.
        camera_from_world: one [4, 4] pose per entry of `positions`, oldest first; all NaN for a skipped frame.
        positions: the dataset position of each pose.
        timestamps: each pose's timestamp in seconds.
        world_is_ground_truth: whether the map's world is the ground truth's (the first pose came from it).
        timers: the run's accumulated seconds and iterations, with one row per frame.
        view_consistency_enabled: whether view-consistency pruning (VCVP / RCVP) ran.
        divergences: (position, reason) of each frame whose tracking diverged.
        recoveries: (position, the first attempt's reason) of each frame whose recovery was accepted.
        skipped: (position, reason) of each frame not processed.
        keyframe_positions: the dataset position of each keyframe, oldest first.
        closed_loops: one record per loop closure (`Slam.closed_loops`).
        loop_refusals: why each verified loop candidate was refused (`Slam.loop_refusals`).
    """

    gmap: "GaussianMap"
    K: torch.Tensor
    semantics: "SemanticSystem | None"
    camera_from_world: list[torch.Tensor]
    positions: list[int]
    timestamps: list[float]
    world_is_ground_truth: bool
    timers: Timers
    view_consistency_enabled: bool
    divergences: list[tuple[int, str]]
    recoveries: list[tuple[int, str]]
    skipped: list[tuple[int, str]]
    keyframe_positions: list[int] = field(default_factory=list)
    closed_loops: list[dict] = field(default_factory=list)
    loop_refusals: list[str] = field(default_factory=list)

    @property
    def device(self) -> torch.device:
        return self.K.device
