"""The SLAM run loop: for each frame, track (motion-model start), then map on mapping frames, keep
keyframes, checkpoint every few keyframes; at the end, evaluate and write the run folder.

`Slam` is the per-frame system (tracking and mapping stay in their own modules); `run` is the loop around
it with the progress bar, checkpoints and the final report.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from neds_slam.run import checkpoint
from neds_slam.run import report
from neds_slam.common import files
from neds_slam.run import folder as run_folder
from neds_slam.run.concurrent import frame_steps
from neds_slam.configs import KeyframeMode, RunConfig, SemanticHead, SlamConfig, dump_yaml
from neds_slam.datasets import DatasetError
from neds_slam.configs.loader import ConfigError
from neds_slam.evaluation import image as image_metrics
from neds_slam.common.locks import FolderLock
from neds_slam.slam.map.densify import initialise_map
from neds_slam.common.errors import RunFolderError, UserError
from neds_slam.slam.map.gaussian_map import GaussianMap, RenderTensors
from neds_slam.common.interrupts import DeferredInterrupt
from neds_slam.slam.back_end.keyframes import KeyframeStore
from neds_slam.slam.view import View
from neds_slam.slam.back_end.loop_closure import LoopDetector, close_loop, move_gaussians
from neds_slam.slam.back_end.mapping import Mapper
from neds_slam.common.poses import invert_rigid, predict_constant_velocity
from neds_slam.slam.map.pruning import default_rules
from neds_slam.run.result import FrameReport, RunResult
from neds_slam.semantics.fusion import SemanticSystem, resolve_num_classes
from neds_slam.common.timing import Timers, synchronized_now
from neds_slam.slam.front_end.tracking import TrackingResult, check_frame_size, track_frame
from neds_slam.slam.map.view_pruning import ViewConsistency
from neds_slam.run.warmup import warm_up

#: The scene's radius as a fraction of the largest measured depth of the mapped frames so far: the scale that
#: size-based pruning holds radii against (`pruning.max_radius_scene_fraction` of it). Not a config key: that
#: fraction sets the pruning scale already, and a second factor would only rescale it.
SCENE_RADIUS_PER_MAX_DEPTH = 0.5

#: The scene radius's floor, in metres, for a first frame whose depths are all tiny.
MIN_SCENE_RADIUS_M = 1e-3


@dataclass(frozen=True)
class TrackedFrame:
    """A frame after tracking (phase 1 of `Slam.process`), before it joins the trajectory and is mapped.

    Attributes:
        position: the frame's dataset position.
        frame: the dataset Frame.
        skipped: why it is not processed (no valid depth), or None.
        number: how many frames were tracked before it (0: the first, which starts the map).
        keyframe: whether it becomes a keyframe (when mapped).
        view: its View at the tracked pose (the first frame's: its start pose).
        result: the tracking result (None for the first frame).
        tracking_s: seconds its tracking took.
    """

    position: int
    frame: object
    skipped: str | None = None
    number: int = 0
    keyframe: bool = False
    view: View | None = None
    result: TrackingResult | None = None
    tracking_s: float = 0.0


@dataclass
class Slam:
    """The per-frame SLAM system over one sequence.

    Args:
        config: the resolved configuration.
        K: [3, 3] intrinsics in pixels, on the device the system runs on.
        semantics: the run's semantic system (labels, codes, SCFF), or None without semantics.
    """

    config: SlamConfig
    K: torch.Tensor
    semantics: SemanticSystem | None = None
    gmap: GaussianMap = field(init=False)
    poses: list[torch.Tensor] = field(init=False, default_factory=list)
    timestamps: list[float] = field(init=False, default_factory=list)
    divergences: list[tuple[int, str]] = field(init=False, default_factory=list)
    positions: list[int] = field(init=False, default_factory=list)
    """The dataset position of each entry of `poses`."""
    skipped: list[tuple[int, str]] = field(init=False, default_factory=list)
    """Frames not processed (position, why): their `poses` entry is NaN."""
    recoveries: list[tuple[int, str]] = field(init=False, default_factory=list)
    """Frames whose first tracking attempt diverged and whose recovery was accepted, with the first's reason."""
    timers: Timers = field(init=False, default_factory=Timers)
    scene_radius_m: float = field(init=False, default=1.0)
    world_is_ground_truth: bool = field(init=False, default=False)
    """Whether the map's world is the ground truth's (the first pose came from it): SplaTAM's ATE
    variant and ground-truth renders are meaningful only then."""
    loop_refusals: list[str] = field(init=False, default_factory=list)
    """Why each verified loop candidate was refused (the detector's lines; retrieval misses left out)."""
    closed_loops: list[dict] = field(init=False, default_factory=list)
    """Each loop closed: the two keyframes, the match and ICP figures, how many Gaussians moved, seconds."""
    followers: dict[int, tuple[int, torch.Tensor]] = field(init=False, default_factory=dict)
    """position of a non-keyframe -> (position of its reference keyframe, its camera_from_world relative to
    that keyframe's [4, 4]): when the back end moves the keyframe, the frame moves with it. Kept only while
    the back end moves poses (`mapping.poses`, `loops`)."""

    def __post_init__(self) -> None:
        cfg = self.config
        self.gmap = new_map(cfg, self.K.device, self.semantics)
        self.keyframes = KeyframeStore(cfg.keyframes, seed=cfg.run.seed)
        self.mapper = Mapper(cfg.mapping, cfg.densify, cfg.map, default_rules(cfg.pruning), seed=cfg.run.seed,
                             semantics=self.semantics, view_consistency=ViewConsistency(cfg.pruning.views))
        self.loops = LoopDetector(cfg.loops, self.K) if cfg.loops.enabled else None

    @property
    def device(self) -> torch.device:
        return self.K.device

    @property
    def moves_poses(self) -> bool:
        """Whether the back end corrects poses after tracking (the window's optimisation, loop closure)."""
        return self.config.mapping.poses.enabled or self.config.loops.enabled

    def keyframe_positions(self) -> list[int]:
        """The dataset positions of the keyframes, oldest first."""
        return [kf.frame_index for kf in self.keyframes.keyframes]

    def apply_poses(self, camera_from_world: dict[int, torch.Tensor]) -> None:
        """The back end's corrected poses (dataset position -> camera_from_world [4, 4]) into the keyframes
        and the trajectory; each frame that follows a moved keyframe moves with it."""
        if not camera_from_world:
            return
        self.keyframes.update_poses(camera_from_world)
        entry = {position: index for index, position in enumerate(self.positions)}
        for position, pose in camera_from_world.items():
            if position in entry:
                self.poses[entry[position]] = pose.detach().to(self.device)
        for position, (reference, relative) in self.followers.items():
            if reference in camera_from_world and position not in camera_from_world and position in entry:
                self.poses[entry[position]] = relative @ camera_from_world[reference].to(self.device)

    def anchor_of(self, view: View, keyframe: bool) -> int | None:
        """The keyframe whose frame index the frame's new Gaussians carry (loop closure moves them with
        it): the frame itself when it becomes a keyframe, else the latest keyframe; None without loops."""
        if self.loops is None:
            return None
        if keyframe or not self.keyframes.keyframes:
            return view.frame_index
        return self.keyframes.keyframes[-1].frame_index

    def close_loops(self, view: View) -> None:
        """Describe the new keyframe and look for a loop to an old one; a verified loop optimises the keyframe
        pose graph, moves the Gaussians with their keyframes and the trajectory with its keyframes."""
        start = synchronized_now(self.device)
        self.loops.add(view)
        keyframes = self.keyframes.keyframes
        edge = self.loops.detect(view, keyframes)
        # The candidates that reached verification: a user asking why no loop closed reads these.
        self.loop_refusals += [line for line in self.loops.last_refusals if "refused" in line]
        if edge is not None:
            before = {kf.frame_index: kf.camera_from_world for kf in keyframes}
            # Earlier loops are not passed on (close_loop's `earlier`): the graph starts from the poses they
            # corrected, and keeping their edges too measured worse on the out-and-back test room.
            after = close_loop(keyframes, edge, self.config.loops)
            moved = move_gaussians(self.gmap, before, after)
            self.apply_poses(after)
            self.closed_loops.append({"old": int(edge.old), "new": int(edge.new), "matches": int(edge.matches),
                                      "inlier_fraction": float(edge.inlier_fraction), "rms_m": float(edge.rms_m),
                                      "gaussians_moved": moved, "seconds": synchronized_now(self.device) - start})
        self.timers.loop_closure_s += synchronized_now(self.device) - start

    def follow(self, position: int, camera_from_world: torch.Tensor) -> None:
        """Tie a frame that is not a keyframe to the latest keyframe, at its pose relative to it now."""
        if self.moves_poses and self.keyframes.keyframes:
            reference = self.keyframes.keyframes[-1]
            relative = camera_from_world @ invert_rigid(reference.camera_from_world.to(camera_from_world.device))
            self.followers[position] = (reference.frame_index, relative.detach())

    def view_of(self, position: int, frame, camera_from_world: torch.Tensor) -> View:
        """A dataset Frame as a View on this system's device (its GT labels ride along only for a map
        with per-Gaussian labels; `with_semantics` adds the head's)."""
        def to(a: np.ndarray | None, dtype=torch.float32):
            return None if a is None else torch.from_numpy(np.ascontiguousarray(a)).to(self.device, dtype)
        labels = to(frame.semantics, torch.int64) if self.config.map.with_labels and self.semantics is None else None
        return View(frame_index=position, color=to(frame.color), depth=to(frame.depth), camera_from_world=camera_from_world,
                    labels=labels)

    def with_semantics(self, view: View, frame, *, keyframe: bool) -> View:
        """The view with the head's labels and the per-pixel codes (SCFF learns first on a keyframe)."""
        if self.semantics is None:
            return view
        inputs = self.semantics.frame_inputs(frame, view.color, view.depth, keyframe=keyframe)
        return replace(view, labels=inputs.labels, codes=inputs.codes)

    def first_pose(self, frame) -> torch.Tensor:
        """The first camera's pose: its ground truth when known (so the map lives in the GT world), else identity."""
        if frame.world_from_camera is not None and frame.pose_valid:
            return invert_rigid(torch.as_tensor(frame.world_from_camera, dtype=torch.float32, device=self.device))
        return torch.eye(4, device=self.device)

    def tracked(self) -> list[tuple[int, torch.Tensor]]:
        """(dataset position, camera_from_world) of the frames that were processed (not skipped), oldest first."""
        skipped = {position for position, _ in self.skipped}
        return [(position, pose) for position, pose in zip(self.positions, self.poses) if position not in skipped]

    def predicted_pose(self, tracked: list[tuple[int, torch.Tensor]]) -> torch.Tensor:
        """The motion model's guess for the next frame's camera_from_world from the tracked poses (`tracked()`)."""
        before = tracked[-2][1] if len(tracked) > 1 and self.config.tracking.constant_velocity else None
        return predict_constant_velocity(tracked[-1][1], before)

    def skip(self, position: int, frame, reason: str) -> FrameReport:
        """Record a frame that is not processed: its pose is NaN (the trajectory, ATE and evaluation leave it
        out), and it neither tracks, maps nor becomes a keyframe."""
        self.skipped.append((position, reason))
        self.poses.append(torch.full((4, 4), float("nan"), device=self.device))
        self.positions.append(position)
        self.timestamps.append(float(frame.timestamp))
        self.timers.per_frame.append({"position": position, "tracking_s": 0.0, "tracking_iterations": 0,
                                      "tracking_coarse_iterations": 0, "icp_inlier_fraction": None,
                                      "icp_accepted": None, "mapping_s": 0.0, "mapping_iterations": 0, "semantic_s": 0.0,
                                      "num_gaussians": self.gmap.num_gaussians})
        self.timers.frames += 1
        return FrameReport(position, float("nan"), self.gmap.num_gaussians, skipped=reason)

    def process(self, position: int, frame) -> FrameReport:
        """Track (after the first frame), then map when due and store keyframes; returns the frame's report.
        A frame without a single valid depth pixel is skipped (`skip`): it can neither start the map nor
        be tracked against it. The three phases (`track`, `commit`, `map_tracked`) are what the concurrent
        loop (neds_slam/run/concurrent.py) runs apart."""
        tracked = self.track(position, frame)
        if tracked.skipped is not None:
            return self.skip(position, frame, tracked.skipped)
        self.commit(tracked)
        return self.map_tracked(tracked)

    def track(self, position: int, frame, gaussians: RenderTensors | None = None) -> TrackedFrame:
        """Phase 1: the frame's pose, tracked against `gaussians` (default: the live map; the concurrent loop
        passes a snapshot). Changes nothing in this object, so it may run while another thread maps."""
        if not bool((frame.depth > 0).any()):
            return TrackedFrame(position, frame, skipped="no valid depth")
        tracked = self.tracked()
        number = len(tracked)
        by_clock = self.config.keyframes.mode is KeyframeMode.INTERVAL
        keyframe = self.keyframes.is_keyframe(number) if by_clock or number == 0 else False
        if number == 0:
            pose = self.first_pose(frame)
            view = self.view_of(position, frame, pose)
            return TrackedFrame(position, frame, number=number, keyframe=keyframe, view=view)
        view = self.view_of(position, frame, torch.eye(4, device=self.device))
        start = synchronized_now(self.device)
        last_position, last_pose = tracked[-1]
        # After skipped frames the camera moved for `gap` frames: one constant-velocity step would be
        # wrong, so the start is the last pose and the divergence limits widen by the gap.
        gap = position - last_position
        initial = self.predicted_pose(tracked) if gap == 1 else last_pose
        # A second attempt from the previous pose only where the first started elsewhere.
        recovery = last_pose if gap == 1 and number > 1 and self.config.tracking.constant_velocity else None
        if gaussians is None:
            gaussians = self.gmap.render_tensors()
        result = track_frame(gaussians, view.color, view.depth, self.K, initial,
                             self.config.tracking, recovery_camera_from_world=recovery,
                             limit_scale=float(self.config.dataset.stride * gap))
        view = replace(view, camera_from_world=result.camera_from_world)
        if not by_clock:  # covisibility: how much of the tracked frame the last keyframe sees
            keyframe = self.keyframes.is_keyframe(number, view, self.K)
        return TrackedFrame(position, frame, number=number, keyframe=keyframe, view=view, result=result,
                            tracking_s=synchronized_now(self.device) - start)

    def commit(self, tracked: TrackedFrame) -> None:
        """Phase 2: the tracked pose joins the trajectory (the next frame's motion model reads it)."""
        result = tracked.result
        if result is not None:
            if result.recovered_from is not None:
                self.recoveries.append((tracked.position, result.recovered_from))
            if result.diverged:
                self.divergences.append((tracked.position, result.reason or "diverged"))
        self.poses.append(tracked.view.camera_from_world.detach())
        self.positions.append(tracked.position)
        self.timestamps.append(float(tracked.frame.timestamp))

    def map_tracked(self, tracked: TrackedFrame, on_densified: Callable | None = None) -> FrameReport:
        """Phase 3: on the first frame start the map; map the frame when due and keep it when a keyframe.
        `on_densified(gmap)` is called once the frame's Gaussians are added, before the optimisation (only
        when the frame is mapped)."""
        frame, number, keyframe, view = tracked.frame, tracked.number, tracked.keyframe, tracked.view
        result = tracked.result
        # A diverged frame's fallback pose is a guess: mapping it would put Gaussians in the wrong place and
        # a keyframe at a wrong pose into every later window. The next frame is tracked from it only.
        mapped = result is None or not result.diverged
        timing = {"position": tracked.position, "tracking_s": tracked.tracking_s,
                  "tracking_iterations": 0 if result is None else result.iterations,
                  "tracking_coarse_iterations": 0 if result is None else result.coarse_iterations,
                  "icp_inlier_fraction": None if result is None else result.icp_inlier_fraction,
                  "icp_accepted": None if result is None else result.icp_accepted, "mapping_s": 0.0,
                  "mapping_iterations": 0, "semantic_s": 0.0}
        # A keyframe is always mapped, also between `mapping.every` frames: a keyframe from a frame that was
        # never mapped would put images the map was never fitted or densified on into every later window.
        due = mapped and (number % self.config.mapping.every == 0 or keyframe)
        if number == 0:
            self.world_is_ground_truth = frame.world_from_camera is not None and bool(frame.pose_valid)
            start = synchronized_now(self.device)
            view = self.with_semantics(view, frame, keyframe=True)
            timing["semantic_s"] = synchronized_now(self.device) - start
            self.scene_radius_m = max(SCENE_RADIUS_PER_MAX_DEPTH * float(view.depth.max()), MIN_SCENE_RADIUS_M)
            initialise_map(self.gmap, view.color, view.depth, self.K, invert_rigid(view.camera_from_world),
                           self.config.map, view.labels, view.codes, anchor=self.anchor_of(view, True))
        elif due:
            start = synchronized_now(self.device)
            view = self.with_semantics(view, frame, keyframe=keyframe)
            timing["semantic_s"] = synchronized_now(self.device) - start
        if due:
            view = self._map(view, number, keyframe, frame, timing, on_densified)
        if mapped and keyframe:
            self.keyframes.add(view)
            if self.loops is not None:
                self.close_loops(view)
        elif number > 0:
            self.follow(tracked.position, view.camera_from_world)
        self.timers.tracking_s += timing["tracking_s"]
        self.timers.tracking_iterations += timing["tracking_iterations"]
        self.timers.tracking_coarse_iterations += timing["tracking_coarse_iterations"]
        self.timers.mapping_s += timing["mapping_s"]
        self.timers.mapping_iterations += timing["mapping_iterations"]
        self.timers.semantic_s += timing["semantic_s"]
        self.timers.per_frame.append({**timing, "num_gaussians": self.gmap.num_gaussians})
        self.timers.frames += 1
        return FrameReport(tracked.position, float("nan") if result is None else result.loss, self.gmap.num_gaussians,
                           None if result is None else result.reason)

    def _map(self, view: View, number: int, keyframe: bool, frame, timing: dict, on_densified: Callable | None) -> View:
        """The mapping call of a frame: its window, then the mapper (densify, view check, iterations, pruning).
        Returns the frame's view at its pose after mapping (moved when `mapping.poses` is on)."""
        start = synchronized_now(self.device)
        if number > 0:
            # The scale grows with what the camera sees: frozen at a first frame close to a wall, it would
            # prune the new Gaussians of a far room (they are born one pixel wide, so larger). From the
            # host copy of the frame: no device read in the loop.
            self.scene_radius_m = max(self.scene_radius_m, SCENE_RADIUS_PER_MAX_DEPTH * float(np.max(frame.depth)))
        window = self.keyframes.select_window(view, self.K)
        window_s = synchronized_now(self.device) - start
        first = self.config.mapping.first_frame_iterations
        # The run's first keyframe fixes the world: the back end never moves it.
        fixed = {self.keyframes.keyframes[0].frame_index if self.keyframes.keyframes else view.frame_index}
        stats = self.mapper.map(self.gmap, window, self.K, self.scene_radius_m,
                                iterations=first if number == 0 and first > 0 else None, keyframe=keyframe,
                                on_densified=on_densified, fixed_frames=fixed, anchor=self.anchor_of(view, keyframe))
        self.apply_poses(stats.moved_poses)
        if view.frame_index in stats.moved_poses:
            view = replace(view, camera_from_world=stats.moved_poses[view.frame_index])
        timing["mapping_s"] = synchronized_now(self.device) - start
        timing["mapping_iterations"] = stats.iterations
        self.timers.window_s += window_s
        self.timers.densify_s += stats.densify_s
        if keyframe and self.mapper.view_consistency.enabled:
            self.timers.view_check_s += stats.view_check_s
            self.timers.view_checks += 1
            self.timers.view_outliers += stats.outliers
        return view

    def result(self) -> RunResult:
        """The run so far as the report reads it (`report.finish_run`)."""
        return RunResult(gmap=self.gmap, K=self.K, semantics=self.semantics, camera_from_world=self.poses,
                         positions=self.positions, timestamps=self.timestamps,
                         world_is_ground_truth=self.world_is_ground_truth, timers=self.timers,
                         view_consistency_enabled=self.mapper.view_consistency.enabled,
                         divergences=self.divergences, recoveries=self.recoveries, skipped=self.skipped,
                         keyframe_positions=self.keyframe_positions(), closed_loops=self.closed_loops,
                         loop_refusals=self.loop_refusals)

    def refine(self) -> None:
        """The optional final map refinement over all keyframes (`mapping.final_iterations`)."""
        start = synchronized_now(self.device)
        self.mapper.refine(self.gmap, self.keyframes.keyframes, self.K, self.scene_radius_m)
        self.timers.refine_s += synchronized_now(self.device) - start

    # ------------------------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict:
        """Everything needed to continue the run (CPU tensors and plain values)."""
        return {"map": self.gmap.state_dict(include_optimizer=True),
                "poses": torch.stack(self.poses).cpu() if self.poses else torch.zeros(0, 4, 4),
                "timestamps": list(self.timestamps), "keyframes": self.keyframes.state(),
                "mapper_generator": self.mapper.generator.get_state(), "divergences": list(self.divergences),
                "recoveries": list(self.recoveries), "skipped": list(self.skipped), "positions": list(self.positions),
                "timers": vars(self.timers).copy(), "scene_radius_m": self.scene_radius_m,
                "world_is_ground_truth": self.world_is_ground_truth,
                "closed_loops": list(self.closed_loops), "loop_refusals": list(self.loop_refusals),
                "followers": {position: (reference, relative.cpu()) for position, (reference, relative) in self.followers.items()},
                "semantics": None if self.semantics is None else self.semantics.state_dict()}

    def load_state_dict(self, state: dict, dataset) -> None:
        """Restore from `state_dict()` output; keyframe images are re-read from `dataset`."""
        self.gmap = GaussianMap.from_state_dict(state["map"], self.device)
        if self.semantics is not None:
            self.semantics.load_state_dict(state["semantics"])
        self.poses = [p.to(self.device) for p in state["poses"]]
        self.timestamps = list(state["timestamps"])
        self.divergences = [tuple(d) for d in state["divergences"]]
        self.recoveries = [tuple(r) for r in state.get("recoveries", [])]
        self.skipped = [tuple(r) for r in state.get("skipped", [])]
        self.positions = list(state.get("positions", range(len(self.poses))))
        self.timers = Timers(**state["timers"])
        self.scene_radius_m = float(state["scene_radius_m"])
        self.world_is_ground_truth = bool(state.get("world_is_ground_truth", False))
        self.closed_loops = list(state.get("closed_loops", []))
        self.loop_refusals = list(state.get("loop_refusals", []))
        self.followers = {int(position): (int(reference), relative.to(self.device))
                          for position, (reference, relative) in state.get("followers", {}).items()}
        self.mapper.generator.set_state(state["mapper_generator"])
        kf = state["keyframes"]
        for position, pose in zip(kf["frame_indices"], kf["poses"]):
            frame = dataset[position]
            view = self.view_of(position, frame, pose.to(self.device))
            if self.semantics is not None:  # the head's labels only: its networks are restored already
                view = replace(view, labels=torch.from_numpy(self.semantics.head.labels(frame)).to(self.device))
            self.keyframes.add(view)
            if self.loops is not None:  # the descriptors are not saved: made again from the images
                self.loops.add(view)
        self.keyframes.restore_generator(kf["generator"], kf.get("decision_generator"))


def run_loop(slam: Slam, dataset, start_position: int, config: SlamConfig, folder: run_folder.RunFolder,
             config_yaml: str, progress, observer: Callable | None) -> None:
    """Process the frames from `start_position`, checkpointing every `run.checkpoint_every_keyframes`
    keyframes. Ctrl-C stops at the end of the frame with a checkpoint (`DeferredInterrupt`), and so does an
    error between frames (the viewer, the progress display); an error inside a frame leaves the last
    periodic checkpoint as it is, since the state it left may be half-updated."""
    def save(next_position: int) -> None:
        checkpoint.save_checkpoint(folder.checkpoint, {"slam": slam.state_dict(), "next_position": next_position,
                                                       "config_yaml": config_yaml,
                                                       "dataset": checkpoint.dataset_identity(dataset)})

    saved_at = completed = start_position
    keyframes_at_last_save = len(slam.keyframes)
    inside_frame = False
    steps = frame_steps(slam, dataset, config.run.concurrent)
    try:
        with DeferredInterrupt() as interrupt:
            for position in range(start_position, len(dataset)):
                tick = time.perf_counter()
                frame = steps.frame(position)
                inside_frame = True
                frame_report = steps.process(position, frame)
                inside_frame, completed = False, position + 1
                if frame_report.skipped is None and frame_report.num_gaussians == 0:
                    raise DegenerateRunError(f"{folder.root}: the map is empty after frame {position}: pruning "
                                             "(pruning.min_opacity, max_radius_scene_fraction, views) or the map's "
                                             "settings removed every Gaussian; stopped, nothing left to track against")
                if observer is not None:  # inside the timed loop: what the viewer costs shows in the FPS
                    observer(slam, frame_report, frame)
                slam.timers.loop_s += time.perf_counter() - tick
                progress.update(frame_report, slam.timers)
                every = config.run.checkpoint_every_keyframes
                if every and len(slam.keyframes) - keyframes_at_last_save >= every and completed < len(dataset):
                    save(completed)
                    saved_at, keyframes_at_last_save = completed, len(slam.keyframes)
                if interrupt.requested:
                    raise KeyboardInterrupt
    except BaseException as error:
        progress.close()
        steps.close()  # a frame tracked ahead is dropped: a resume tracks it again
        if not inside_frame and saved_at < completed < len(dataset):
            save(completed)
            if not isinstance(error, DegenerateRunError):  # its own line names the checkpoint kept
                print(f"{folder.checkpoint}: saved after frame {completed - 1}; --resume continues at frame "
                      f"{completed}", file=sys.stderr)
        raise
    steps.close()
    progress.close()


def new_map(config: SlamConfig, device: torch.device, semantics: SemanticSystem | None) -> GaussianMap:
    """An empty map with the run's per-Gaussian features: the semantic codes when semantics are on
    (their size and range come from the semantics section), else `map.feature_dim` plain features."""
    # Loop closure moves each Gaussian with the keyframe it was made from: the map records it.
    anchors = config.loops.enabled
    if semantics is None:
        return GaussianMap(config.map.feature_dim, with_labels=config.map.with_labels, device=device, with_anchors=anchors)
    return GaussianMap(semantics.gaussian_dim, with_labels=config.map.with_labels, device=device,
                       feature_range=semantics.feature_range, with_anchors=anchors)



#: The smallest image side a run accepts: SSIM's 11 x 11 window must fit.
MIN_IMAGE_SIZE_PX = 16


#: Median depths (metres) of a frame that an RGB-D camera indoors can see; outside, the depth scale is
#: probably wrong (`depth_scale: 1` on millimetre PNGs ran with a 222 m depth error and no word).
PLAUSIBLE_MEDIAN_DEPTH_M = (0.1, 20.0)


def warn_on_depth_units(dataset, frames: int = 3) -> None:
    """Print a warning when the first frame with valid depth (of the first `frames`) has a median depth
    outside `PLAUSIBLE_MEDIAN_DEPTH_M`: the run goes on (a very large or small scene is possible)."""
    for position in range(min(frames, len(dataset))):
        depth = dataset[position].depth
        valid = depth[depth > 0]
        if valid.size == 0:
            continue
        median = float(np.median(valid))
        low, high = PLAUSIBLE_MEDIAN_DEPTH_M
        if not low <= median <= high:
            print(f"warning: {dataset.root}: the median depth of frame {position} is {median:.4g} m at "
                  f"{dataset.depth_scale:g} stored units per metre; check dataset.depth_scale (millimetre PNGs: "
                  "1000, the Replica layout: 6553.5)", file=sys.stderr)
        return


def check_dataset(dataset, config: RunConfig, *, label_count: int | None = None) -> None:
    """What can be checked before the first frame: the image size and (with `run.check_frames`) every
    frame's files, decoded once (with `label_count`, the label images' ids below it); prints what it found.

    Raises:
        DatasetError: images too small for SLAM, the first bad file, or no frame with valid depth.
    """
    dataset.check_size_for_slam(MIN_IMAGE_SIZE_PX)
    warn_on_depth_units(dataset)
    if not config.check_frames:
        return
    start = time.perf_counter()
    no_depth = dataset.check_frames(label_count=label_count)
    if len(no_depth) == len(dataset):
        raise DatasetError(dataset.root, f"none of the {len(dataset)} frames has a valid depth pixel "
                                         "(check dataset.depth_scale and dataset.max_depth_m)")
    note = ""
    if no_depth:
        shown = ", ".join(str(p) for p in no_depth[:8]) + (", ..." if len(no_depth) > 8 else "")
        note = f"; {len(no_depth)} without valid depth will be skipped (frames {shown})"
    print(f"checked the files of {len(dataset)} frames in {time.perf_counter() - start:.1f} s{note}")


def check_same_sequence(folder: run_folder.RunFolder, metrics: dict, dataset) -> None:
    """Refuse to take a completed run's metrics for another sequence's (a resume with another --data but the
    same config used to print the other dataset's metrics as this one's). Runs written before metrics.json
    named their sequence pass."""
    saved, here = metrics.get("dataset"), checkpoint.dataset_identity(dataset)
    if isinstance(saved, dict) and saved != here:
        raise RunFolderError(f"{folder.root}: holds a completed run of another sequence ({saved.get('root')}, "
                             f"{saved.get('frames')} frames) than this one ({here['root']}, {here['frames']} frames); "
                             "--overwrite replaces it, or choose another --out")


class DegenerateRunError(UserError):
    """The run's map emptied or degenerated (`degenerate_map`): the run stops without reporting success;
    what it has is kept (the checkpoint, the trajectory so far, the map)."""


#: A finished map is degenerate when it holds fewer Gaussians than this fraction of one frame's pixels: it
#: cannot explain even 1% of a single view (48 x 32 frames: fewer than 16; 640 x 480: fewer than 3,072). An
#: empty map (pruning removed every Gaussian) stops the run at once; frames with one valid depth pixel each
#: end with a handful of Gaussians, and are caught by this bound.
MIN_GAUSSIANS_PER_FRAME_PIXEL = 0.01


def degenerate_map(num_gaussians: int, width: int, height: int) -> str | None:
    """What is wrong with a finished map of `num_gaussians` for `width` x `height` frames, or None when it
    is not degenerate (see `MIN_GAUSSIANS_PER_FRAME_PIXEL`)."""
    least = max(1, int(np.ceil(MIN_GAUSSIANS_PER_FRAME_PIXEL * width * height)))
    if num_gaussians >= least:
        return None
    return (f"the map is degenerate: {num_gaussians} Gaussians, fewer than {least} (1% of one {width} x {height} "
            "frame's pixels); too few valid depth pixels (check dataset.depth_scale, dataset.max_depth_m and the "
            "depth images) or pruning removed them")


def non_finite_map(tensors: dict[str, torch.Tensor]) -> str | None:
    """What is wrong with a finished map whose quantities (name -> [N, ...]) hold NaN or infinity, or None
    when every value is finite: such a map renders and exports nothing sensible (learning rates too high
    for the scene blow the optimisation up), so the run must not report it as a success."""
    for name, tensor in tensors.items():
        if tensor.numel() == 0:
            continue
        bad = int((~torch.isfinite(tensor.detach().reshape(tensor.shape[0], -1)).all(dim=1)).sum())
        if bad:
            return (f"the map is not finite: {name} of {bad} of {tensor.shape[0]} Gaussians is NaN or infinite; "
                    "the optimisation diverged (check mapping.lr and the tracking learning rates)")
    return None


def check_report_inputs(config: RunConfig) -> None:
    """What the report after the loop reads, checked before the first frame (a bad `run.lpips_weights`
    crashed the run after the whole SLAM loop, with no metrics).

    Raises:
        ConfigError: `run.lpips_weights` names a file that is not LPIPS weights.
    """
    if config.lpips_weights is not None:
        problem = image_metrics.lpips_weights_problem(config.lpips_weights)
        if problem:
            shown = config.lpips_weights if str(config.lpips_weights).strip() else repr(config.lpips_weights)
            raise ConfigError(f"run.lpips_weights: {shown}: {problem}; it must be the LPIPS "
                              "(AlexNet) weights file docs/datasets.md describes, or null for no LPIPS")


def run(dataset, config: SlamConfig, out_dir: str | Path, *, device: torch.device | str = "cpu",
        resume: bool = False, overwrite: bool = False, observer: Callable | None = None) -> dict:
    """Run SLAM over `dataset`, writing the run folder `out_dir`; returns the metrics dict.

    The folder is locked for this run while it runs (neds_slam/common/locks.py): a second run, resume or
    overwrite into it meanwhile is refused. A run whose map empties or degenerates (`degenerate_map`)
    keeps its checkpoint and trajectory and raises DegenerateRunError instead of reporting success. Before
    the report a checkpoint of the finished loop is saved, so a run that fails in its report is resumed
    into its report (`--resume`, with a corrected `REPORT_KEYS` value if need be), not run again.

    Args:
        dataset: an opened `neds_slam.datasets.RGBDDataset` (already ranged/strided/downscaled by config.dataset).
        config: the resolved configuration (saved as config.yaml).
        out_dir: the run folder.
        device: where the map and the optimisation live.
        resume: continue the run in out_dir (from its checkpoint when there is one); its config must match.
        overwrite: replace whatever run is in out_dir, or write into a non-empty folder that is not one.
        observer: called as observer(slam, frame_report, frame) after each frame (the live viewer).

    Raises:
        RunFolderError: out_dir holds a run (or other files) and neither flag allows using it, or a resume
            whose config differs from the run's (see `RunFolder.prepare`).
        LockedError: another live process writes out_dir.
        DegenerateRunError: the map emptied or degenerated.
    """
    folder = run_folder.RunFolder(Path(out_dir))
    with FolderLock(folder.root, "run"):
        return _run_locked(dataset, config, folder, device=device, resume=resume, overwrite=overwrite,
                           observer=observer)


def _run_locked(dataset, config: SlamConfig, folder: run_folder.RunFolder, *, device, resume: bool,
                overwrite: bool, observer: Callable | None) -> dict:
    """`run`'s body, with the folder locked."""
    config_yaml = dump_yaml(config)
    found = folder.prepare(config_yaml, resume=resume, overwrite=overwrite)
    labels = config.semantics.enabled and config.semantics.head in (SemanticHead.GT, SemanticHead.NOISY)
    check_dataset(dataset, config.run, label_count=resolve_num_classes(config.semantics, dataset) if labels else None)
    check_frame_size(config.tracking, dataset.width, dataset.height)
    check_report_inputs(config.run)
    device = torch.device(device)
    semantics = SemanticSystem(config.semantics, dataset, device, seed=config.run.seed) if config.semantics.enabled else None
    if semantics is not None and config.run.check_frames:
        semantics.check_files(dataset)  # predicted labels and feature files, before the first frame
    slam = Slam(config, torch.as_tensor(dataset.K, dtype=torch.float32, device=device), semantics)
    start_position, refined = 0, False
    if resume and found.checkpoint:
        state = checkpoint.load_checkpoint(folder.checkpoint, expected_config_yaml=config_yaml,
                                           expected_dataset=checkpoint.dataset_identity(dataset))
        slam.load_state_dict(state["slam"], dataset)
        start_position, refined = int(state["next_position"]), bool(state.get("refined", False))
        if refined:
            print(f"{folder.root}: every frame was processed; resuming at the report")
        else:
            print(f"{folder.root}: resuming at frame {start_position} of {len(dataset)}")
    elif resume and found.complete:
        metrics = folder.read_metrics()
        check_same_sequence(folder, metrics, dataset)
        print(f"{folder.root}: run already complete; nothing to resume")
        report.print_metrics(metrics)
        return metrics
    elif resume:
        print(f"{folder.root}: no checkpoint, starting from frame 0")
    if found.replaces_run:  # only now, with every check passed: a refused run must not cost the old one
        folder.remove_previous_run()
    folder.create()
    files.write_text(folder.config, config_yaml)
    files.write_intrinsics(folder.intrinsics, dataset.K, dataset.width, dataset.height)
    if config.run.warmup and start_position < len(dataset):
        # Per process, not per run: a resumed run pays it again, and its time adds to the total.
        slam.timers.warmup_s += warm_up(config, device)
    progress = report.Progress(len(dataset), start_position, enabled=config.run.progress)
    try:
        run_loop(slam, dataset, start_position, config, folder, config_yaml, progress, observer)
    except DegenerateRunError as error:
        report.write_trajectories(slam.result(), dataset, folder)
        raise DegenerateRunError(f"{error}; kept {folder.checkpoint.name} and {folder.trajectory_est.name} "
                                 "so far (--overwrite with another config runs it again)") from None
    if not refined:
        slam.refine()
        # The finished loop, kept until the report is written: a report that fails (a full disk, a bad
        # file) is resumed from here, not run again from the last keyframe checkpoint.
        checkpoint.save_checkpoint(folder.checkpoint, {"slam": slam.state_dict(), "next_position": len(dataset),
                                                       "refined": True, "config_yaml": config_yaml,
                                                       "dataset": checkpoint.dataset_identity(dataset)})
    problem = (degenerate_map(slam.gmap.num_gaussians, dataset.width, dataset.height)
               or non_finite_map(slam.gmap.leaf_parameters()))
    if problem:
        report.write_trajectories(slam.result(), dataset, folder)
        slam.gmap.save(folder.map)
        raise DegenerateRunError(f"{folder.root}: {problem}; no metrics written; kept {folder.checkpoint.name}, "
                                 f"{folder.map.name} and the trajectories")
    metrics = report.finish_run(slam.result(), dataset, folder, config.run)
    folder.checkpoint.unlink(missing_ok=True)
    report.print_metrics(metrics)
    return metrics
