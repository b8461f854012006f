"""The run loop's viewer observer: after each frame, if a page is open and enough time has passed, send the
map, the trajectories, the current camera with its frame and render, and the run's numbers.

Cost control: with no page open it returns at once (one check of the client list); otherwise the map
(the costly part: a copy of every Gaussian to the host and its serialisation) goes at most every
`map_every_s` and the rest at most every `frame_every_s`. docs/benchmarks.md measures the overhead.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from neds_slam.export.splats import GaussianSplats
from neds_slam.common.poses import invert_rigid
from neds_slam.viewer.scene import UP_VECTORS, camera_pose, overview_camera, splat_arrays
from neds_slam.viewer.server import MapViewer

#: The live map is a subset beyond this many Gaussians: the page stays smooth and the copy cheap.
LIVE_MAX_SPLATS = 150_000


@dataclass
class LiveViewer:
    """Call it with (slam, report, frame) after each processed frame.

    Args:
        viewer: the page's server.
        gt_world_from_camera: [N, 4, 4] the dataset's ground truth (NaN rows where unknown), or None.
        map_every_s: least seconds between two map updates.
        frame_every_s: least seconds between two camera / image / numbers updates.
    """

    viewer: MapViewer
    gt_world_from_camera: np.ndarray | None = None
    map_every_s: float = 2.0
    frame_every_s: float = 0.5
    updates: int = field(init=False, default=0)
    failed: bool = field(init=False, default=False)
    seconds: float = field(init=False, default=0.0)
    _last_map: float = field(init=False, default=-1e9)
    _last_frame: float = field(init=False, default=-1e9)
    _sent_gt: bool = field(init=False, default=False)
    _framed: bool = field(init=False, default=False)

    def __call__(self, slam, report, frame) -> None:
        if self.failed or report.skipped or not self.viewer.has_clients():
            return
        try:
            self._update(slam, report, frame)
        except Exception as error:  # the viewer must never end a run: say so once and stop updating
            self.failed = True
            print(f"viewer: updates stopped after an error ({type(error).__name__}: {error}); the run goes on",
                  file=sys.stderr)

    def _update(self, slam, report, frame) -> None:
        now = time.perf_counter()
        if now - self._last_frame < self.frame_every_s:
            return
        self._last_frame = now
        self._send_frame(slam, report, frame)
        if now - self._last_map >= self.map_every_s:
            self._last_map = now
            self._send_map(slam)
        self.updates += 1
        self.seconds += time.perf_counter() - now

    def _send_frame(self, slam, report, frame) -> None:
        from neds_slam.run.report import render_final_map

        pose = slam.poses[-1]
        world_from_camera = invert_rigid(pose.double()).cpu().numpy()
        height, width = frame.depth.shape
        camera = camera_pose(world_from_camera, slam.K.cpu().numpy(), width, height)
        rendered = render_final_map(slam.gmap, pose, slam.K, width, height).color.clamp(0, 1).cpu().numpy()
        thumbnail = (np.clip(frame.color[::4, ::4], 0, 1) * 255).astype(np.uint8)
        self.viewer.set_camera(camera, thumbnail)
        self.viewer.set_frame_images(frame.color, rendered)
        centres = invert_rigid(torch.stack(slam.poses).double())[:, :3, 3].cpu().numpy()  # one copy, NaN rows
        centres = centres[np.isfinite(centres).all(axis=1)]  # for skipped frames dropped on the host
        self.viewer.set_trajectory("estimate", centres, (230, 60, 40))
        if self.gt_world_from_camera is not None and not self._sent_gt:
            self.viewer.set_trajectory("ground_truth", self.gt_world_from_camera[:, :3, 3], (60, 60, 60))
            self._sent_gt = True
        timers = slam.timers
        fps = timers.frames / timers.loop_s if timers.loop_s > 0 else 0.0
        loss = "-" if np.isnan(report.tracking_loss) else f"{report.tracking_loss:.4g}"
        self.viewer.set_stats({"frame": str(report.position), "FPS": f"{fps:.2f}",
                               "Gaussians": f"{report.num_gaussians:,}", "tracking loss": loss,
                               "keyframes": str(len(slam.keyframes))})

    def _send_map(self, slam) -> None:
        splats = GaussianSplats.from_map(slam.gmap)
        arrays = splat_arrays(splats, max_count=LIVE_MAX_SPLATS)[0]
        self.viewer.set_splats(lambda rgbs: arrays, {})
        if not self._framed:  # aim a newly opened page at the first map
            self._framed = True
            from neds_slam.export.run_inputs import resolve_world_up

            gt = self.gt_world_from_camera
            known = None if gt is None else gt[np.isfinite(gt).all(axis=(1, 2))]
            world_up = resolve_world_up("auto", None, known if known is not None and len(known) else None).value
            position, look_at = overview_camera(arrays.centers, np.asarray(UP_VECTORS[world_up]))
            self.viewer.set_view(world_up, position, look_at)
