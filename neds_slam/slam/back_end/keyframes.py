"""Keyframes and the mapping window chosen by overlap with the current frame (as SplaTAM does).

Overlap: sample pixels of the current frame with a measured depth, back-project them to the world with the
current pose, and count for each keyframe how many land inside its image and in front of its camera.

A frame becomes a keyframe on a clock (`keyframes.mode: interval`, every `keyframes.every` frames) or by
covisibility (`covisibility`): when the share of its sampled points the last keyframe sees falls below
`keyframes.min_overlap`, or `keyframes.max_gap` frames after the last keyframe. A camera that turns fast
leaves the last keyframe's view sooner and so gets keyframes more often.
"""

from __future__ import annotations

from dataclasses import replace

import torch

from neds_slam.configs import KeyframeConfig, KeyframeMode
from neds_slam.slam.map.densify import backproject
from neds_slam.common.poses import invert_rigid
from neds_slam.slam.view import View


def sample_world_points(depth: torch.Tensor, K: torch.Tensor, world_from_camera: torch.Tensor, samples: int,
                        generator: torch.Generator | None = None) -> torch.Tensor:
    """Up to `samples` world points [P, 3] back-projected from random valid-depth pixels of one frame.

    Args:
        depth: [H, W] metres (0 = invalid).
        K: [3, 3] intrinsics in pixels.
        world_from_camera: [4, 4] the frame's pose.
        samples: how many pixels to draw (without replacement; all valid pixels when fewer).
        generator: a CPU torch.Generator for reproducible draws.
    """
    valid = depth > 0
    flat = torch.nonzero(valid.reshape(-1), as_tuple=True)[0]
    if flat.numel() > samples:
        pick = torch.randperm(flat.numel(), generator=generator)[:samples].to(flat.device)
        flat = flat[pick]
    mask = torch.zeros(valid.numel(), dtype=torch.bool, device=depth.device)
    mask[flat] = True
    return backproject(depth, K, world_from_camera, mask.view_as(valid))


def overlap_counts(points_world: torch.Tensor, cameras_from_world: torch.Tensor, K: torch.Tensor,
                   width: int, height: int) -> torch.Tensor:
    """How many of the points land inside each camera's image and in front of it: [F] int64.

    Args:
        points_world: [P, 3] world points, metres.
        cameras_from_world: [F, 4, 4] the keyframes' poses.
        K: [3, 3] intrinsics in pixels (pixel (u, v) centred at (u, v)).
        width, height: image size in pixels.
    """
    if cameras_from_world.shape[0] == 0:
        return torch.zeros(0, dtype=torch.int64, device=points_world.device)
    points_camera = points_world[None] @ cameras_from_world[:, :3, :3].transpose(-1, -2) + cameras_from_world[:, None, :3, 3]
    z = points_camera[..., 2]
    safe_z = torch.where(z > 0, z, torch.ones_like(z))
    u = K[0, 0] * points_camera[..., 0] / safe_z + K[0, 2]
    v = K[1, 1] * points_camera[..., 1] / safe_z + K[1, 2]
    inside = (z > 0) & (u >= -0.5) & (u < width - 0.5) & (v >= -0.5) & (v < height - 0.5)
    return inside.sum(dim=-1)


class KeyframeStore:
    """The keyframes seen so far, and the window selection for mapping.

    Args:
        config: keyframe spacing, window size and overlap sample count.
        seed: seed of the overlap pixel sampling.
    """

    def __init__(self, config: KeyframeConfig, seed: int = 0):
        self.config = config
        self.keyframes: list[View] = []
        self._generator = torch.Generator().manual_seed(seed)
        # The covisibility decision draws its own samples, so that it leaves the window's draws as they are.
        self._decision_generator = torch.Generator().manual_seed(seed + 1)

    def __len__(self) -> int:
        return len(self.keyframes)

    def is_keyframe(self, frame_number: int, view: View | None = None, K: torch.Tensor | None = None) -> bool:
        """Whether the `frame_number`-th processed frame (0-based) becomes a keyframe.

        Args:
            frame_number: how many frames were processed before this one.
            view: the frame at its tracked pose; needed in covisibility mode (after the first frame).
            K: [3, 3] intrinsics in pixels; needed with `view`.
        """
        if self.config.mode is KeyframeMode.INTERVAL:
            return frame_number % self.config.every == 0
        if frame_number == 0 or not self.keyframes:
            return True
        if view is None or K is None:
            raise ValueError("view, K: covisibility keyframes need the tracked frame and the intrinsics")
        return self.covisible_fraction(view, K) < self.config.min_overlap or \
            view.frame_index - self.keyframes[-1].frame_index >= self.config.max_gap

    def covisible_fraction(self, view: View, K: torch.Tensor) -> float:
        """The share of the frame's sampled valid-depth points, back-projected at its pose, that land inside
        the last keyframe's image in front of it (0 without keyframes or valid depth). One host read."""
        if not self.keyframes:
            return 0.0
        height, width = view.depth.shape
        points = sample_world_points(view.depth, K, invert_rigid(view.camera_from_world),
                                     self.config.overlap_samples, self._decision_generator)
        if points.shape[0] == 0:
            return 0.0
        last = self.keyframes[-1].camera_from_world.to(points.device)
        return float(overlap_counts(points, last[None], K, width, height)[0]) / points.shape[0]

    def update_poses(self, camera_from_world: dict[int, torch.Tensor]) -> None:
        """Give the keyframes whose frame index is a key their new camera_from_world [4, 4] (the back end's
        corrections); the others stay."""
        self.keyframes = [replace(kf, camera_from_world=camera_from_world[kf.frame_index].to(kf.camera_from_world.device))
                          if kf.frame_index in camera_from_world else kf for kf in self.keyframes]

    def add(self, view: View) -> None:
        """Store a keyframe: its images in pinned host memory, or as they are with `keep_on_device`."""
        self.keyframes.append(replace(view, codes=None) if self.config.keep_on_device else view.images_to_host())

    def select_window(self, current: View, K: torch.Tensor) -> list[View]:
        """The mapping window: the current frame, the latest keyframe and the best-overlapping others.

        Keyframes with no overlap are never chosen; the window holds at most `window_size` views, the
        current one first, with their images on the current view's device.
        """
        window = [current]
        if not self.keyframes or self.config.window_size <= 1:
            return window
        candidates = [kf for kf in self.keyframes[:-1] if kf.frame_index != current.frame_index]
        latest = self.keyframes[-1]
        others = max(0, self.config.window_size - 2)
        if candidates and others:
            height, width = current.depth.shape
            points = sample_world_points(current.depth, K, invert_rigid(current.camera_from_world),
                                         self.config.overlap_samples, self._generator)
            poses = torch.stack([kf.camera_from_world for kf in candidates])
            counts = overlap_counts(points, poses, K, width, height).tolist()
            ranked = sorted(range(len(candidates)), key=lambda i: -counts[i])
            window += [candidates[i] for i in ranked[:others] if counts[i] > 0]
        if latest.frame_index != current.frame_index:
            window.append(latest)
        return [view.images_to(current.depth.device) for view in window[: self.config.window_size]]

    def state(self) -> dict:
        """What a checkpoint needs to rebuild the store: frame indices and poses (images are re-read)."""
        return {"frame_indices": [kf.frame_index for kf in self.keyframes],
                "poses": [kf.camera_from_world.detach().cpu() for kf in self.keyframes],
                "generator": self._generator.get_state(),
                "decision_generator": self._decision_generator.get_state()}

    def restore_generator(self, state: torch.Tensor, decision_state: torch.Tensor | None = None) -> None:
        """Continue the overlap sampling's random streams from a checkpoint (a checkpoint from before the
        covisibility decision has no stream of it: that one starts afresh)."""
        self._generator.set_state(state)
        if decision_state is not None:
            self._decision_generator.set_state(decision_state)
