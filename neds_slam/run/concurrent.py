"""The run loop's frame steps, one after the other or with tracking running ahead (`run.concurrent`).

Sequentially a frame is tracked, then mapped. Concurrently (the real-time mode) frame t+1 is tracked in a
second thread while the loop's thread maps frame t, so that neither waits for the other:

    loop thread:      commit(t)  densify(t)  snapshot  optimise(t) ...........  commit(t+1)  densify(t+1) ...
    tracking thread:                                   track(t+1) on snapshot   |              track(t+2) ...

Ordering that cannot corrupt anything:
- Tracking reads a snapshot of the map taken once frame t's Gaussians are added and before its mapping
  iterations run (so it sees the geometry frame t revealed, only not yet refined by frame t's mapping),
  never the live map that the mapping iterations and their Adam step change in place. The first frame is
  mapped in full before the second is tracked: its fit is the whole map then.
- `Slam.track` changes nothing in the Slam; its result joins the trajectory (`Slam.commit`) in the loop's
  thread before the next frame's tracking starts (which needs it for its motion model), and after the
  frame before it was mapped, so the trajectory, the keyframes and the timers are only ever written by
  the loop's thread, and a checkpoint between frames holds exactly the frames before its position
  (a frame tracked ahead is tracked again after a resume).
- On CUDA the tracking thread works on its own stream: it waits for the snapshot on the loop's stream,
  and the loop's stream waits for the tracked frame before using it; tensors crossing between the two
  are recorded on the stream that uses them, so the caching allocator does not hand out their memory
  while the other stream may still read it.
- A KeyboardInterrupt, SystemExit or other stop (a BaseException that is not an Exception) raised while a
  frame is tracked ahead reaches the loop's thread before that frame begins (`frame`), so the run stops
  as on Ctrl-C: at the end of the frame before, with a checkpoint. An ordinary error there is raised by
  the frame's step, and one of a tracking dropped by `close` is dropped with it (a resume tracks the frame
  again), while a stop never is.
The renderer is safe for the two threads (docs/wsplat.md, "Two threads at once").
"""

from __future__ import annotations

import dataclasses
import sys
from concurrent.futures import Future, ThreadPoolExecutor

import torch

from neds_slam.slam.map.gaussian_map import RenderTensors
from neds_slam.run.result import FrameReport


class SequentialSteps:
    """Each frame tracked, then mapped (`Slam.process`)."""

    def __init__(self, slam, dataset):
        self.slam = slam
        self.dataset = dataset

    def frame(self, position: int):
        return self.dataset[position]

    def process(self, position: int, frame) -> FrameReport:
        return self.slam.process(position, frame)

    def close(self) -> None:
        pass


def map_snapshot(gaussians: RenderTensors) -> RenderTensors:
    """A copy of what tracking renders, apart from the live map (whose storage mapping updates in place).
    Radii and opacities are computed fresh by `render_tensors`; the means and colours are views of the
    map's storage, so they are copied. Features are not rendered by tracking."""
    return RenderTensors(gaussians.means.clone(), gaussians.radii, gaussians.opacities, gaussians.colors.clone(), None)


def _tensors_of(tracked) -> list[torch.Tensor]:
    """The tensors a TrackedFrame carries (its view's images and pose, the tracking result's pose)."""
    found = []
    for value in (tracked.view, tracked.result):
        if value is None:
            continue
        for item in dataclasses.fields(value):
            tensor = getattr(value, item.name)
            if isinstance(tensor, torch.Tensor):
                found.append(tensor)
    return found


def _stop_raised(future: Future) -> BaseException | None:
    """What `future` raised if it is a stop (a BaseException that is not an Exception: KeyboardInterrupt,
    SystemExit, Terminated), else None; waits for it to finish."""
    error = future.exception()
    return None if error is None or isinstance(error, Exception) else error


class ConcurrentSteps:
    """Frame t+1 tracked in a second thread while frame t is mapped (see the module docstring)."""

    def __init__(self, slam, dataset):
        self.slam = slam
        self.dataset = dataset
        self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="neds-tracking")
        self.cuda = slam.device.type == "cuda"
        self.stream = torch.cuda.Stream(slam.device) if self.cuda else None
        self.ahead: tuple[int, object, Future] | None = None  # (position, frame, its tracking)

    def frame(self, position: int):
        """The frame at `position`; raises a stop its tracking ahead raised, before the frame begins."""
        if self.ahead is not None and self.ahead[0] == position:
            stop = _stop_raised(self.ahead[2])
            if stop is not None:
                self.ahead = None
                raise stop
            return self.ahead[1]
        return self.dataset[position]

    def process(self, position: int, frame) -> FrameReport:
        slam = self.slam
        tracked = self._tracked(position, frame)
        if tracked.skipped is not None:
            report = slam.skip(position, frame, tracked.skipped)
            self._track_ahead(position + 1)
            return report
        slam.commit(tracked)
        started: list[bool] = []

        def track_ahead(_gmap) -> None:  # once this frame's Gaussians are in, before its optimisation
            self._track_ahead(position + 1)
            started.append(True)

        # The first frame's fit (mapping.first_frame_iterations) is the whole map the second frame is
        # tracked against: nothing runs ahead of it.
        first = tracked.number == 0
        report = slam.map_tracked(tracked, on_densified=None if first else track_ahead)
        if not started:  # the frame was not mapped, or was the first
            self._track_ahead(position + 1)
        return report

    def _tracked(self, position: int, frame):
        if self.ahead is None or self.ahead[0] != position:
            self._drain()
            return self.slam.track(position, frame)
        _, _, future = self.ahead
        self.ahead = None
        tracked = future.result()
        if self.cuda:
            current = torch.cuda.current_stream(self.slam.device)
            current.wait_stream(self.stream)
            for tensor in _tensors_of(tracked):
                tensor.record_stream(current)
        return tracked

    def _track_ahead(self, position: int) -> None:
        if position >= len(self.dataset):
            return
        frame = self.dataset[position]
        snapshot = map_snapshot(self.slam.gmap.render_tensors())
        ready = None
        if self.cuda:
            ready = torch.cuda.current_stream(self.slam.device).record_event()
            for tensor in (snapshot.means, snapshot.radii, snapshot.opacities, snapshot.colors):
                tensor.record_stream(self.stream)
        self.ahead = (position, frame, self.pool.submit(self._track, position, frame, snapshot, ready))

    def _track(self, position: int, frame, snapshot: RenderTensors, ready):
        if not self.cuda:
            return self.slam.track(position, frame, snapshot)
        with torch.cuda.stream(self.stream):
            self.stream.wait_event(ready)
            return self.slam.track(position, frame, snapshot)

    def _drain(self) -> None:
        """Waits for a tracking in flight and drops it (it is tracked again when its frame comes); a stop it
        raised is raised here, unless another exception is already on its way out (the run stops anyway)."""
        if self.ahead is not None:
            _, _, future = self.ahead
            self.ahead = None
            stop = _stop_raised(future)  # an ordinary error is dropped: its frame fails again if it must
            if stop is not None and sys.exc_info()[1] is None:
                raise stop

    def close(self) -> None:
        try:
            self._drain()
        finally:
            self.pool.shutdown(wait=True)


def frame_steps(slam, dataset, concurrent: bool):
    """The run loop's frame steps: ConcurrentSteps for `run.concurrent`, else SequentialSteps."""
    return ConcurrentSteps(slam, dataset) if concurrent else SequentialSteps(slam, dataset)
