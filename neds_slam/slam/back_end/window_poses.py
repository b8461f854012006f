"""The mapping window's poses as variables of the map's optimisation (bundle adjustment over the window).

Each movable view's camera_from_world is `exp(xi) @ camera_from_world_at_start`, with xi = (rotation,
translation) a small se(3) step in the camera's frame, starting at zero. The steps are the optimised
variables, on an Adam of their own (one rotation and one translation tensor per view, each with its
learning rate), so a view that was not drawn in an iteration gets no update at all. At the end each pose
is composed once and its rotation projected back onto SO(3): a float32 rotation matrix never accumulates
thousands of small products.
"""

from __future__ import annotations

from typing import Iterable, Sequence

import torch

from neds_slam.common.poses import orthonormalise
from neds_slam.configs import WindowPosesConfig
from neds_slam.slam.view import View


def twist_matrix(rotation: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """The se(3) element [4, 4] of a rotation vector [3] (radians) and a translation [3] (metres)."""
    wx, wy, wz = rotation.unbind(-1)
    zero = torch.zeros_like(wx)
    top = torch.stack([torch.stack([zero, -wz, wy, translation[0]]),
                       torch.stack([wz, zero, -wx, translation[1]]),
                       torch.stack([-wy, wx, zero, translation[2]])])
    return torch.cat([top, torch.zeros((1, 4), dtype=top.dtype, device=top.device)])


def se3_exp(rotation: torch.Tensor, translation: torch.Tensor) -> torch.Tensor:
    """exp of the twist (rotation [3] rad, translation [3] m): a rigid transform [4, 4], differentiable."""
    return torch.linalg.matrix_exp(twist_matrix(rotation, translation))


class WindowPoses:
    """The poses of one mapping call's window, the movable ones as optimisation variables.

    Args:
        window: the views, current frame first, with their poses at the start of the call.
        fixed: frame indices whose poses stay as they are (the run's first keyframe, which fixes the
            world's gauge).
        config: the learning rates.
    """

    def __init__(self, window: Sequence[View], fixed: Iterable[int], config: WindowPosesConfig):
        fixed = set(fixed)
        self._start = [view.camera_from_world.detach() for view in window]
        self._frames = [view.frame_index for view in window]
        self._steps: list[tuple[torch.Tensor, torch.Tensor] | None] = []
        rotations, translations = [], []
        for view, start in zip(window, self._start):
            if view.frame_index in fixed:
                self._steps.append(None)
                continue
            rotation = torch.zeros(3, dtype=start.dtype, device=start.device, requires_grad=True)
            translation = torch.zeros(3, dtype=start.dtype, device=start.device, requires_grad=True)
            self._steps.append((rotation, translation))
            rotations.append(rotation)
            translations.append(translation)
        self._optimizer = None
        if rotations:
            self._optimizer = torch.optim.Adam([{"params": rotations, "lr": config.lr_rotation},
                                                {"params": translations, "lr": config.lr_translation}])

    @property
    def movable(self) -> int:
        """How many of the window's poses are variables."""
        return sum(step is not None for step in self._steps)

    def camera_from_world(self, index: int) -> torch.Tensor:
        """The `index`-th view's current camera_from_world [4, 4]: differentiable in its step when movable."""
        step = self._steps[index]
        if step is None:
            return self._start[index]
        return se3_exp(*step) @ self._start[index]

    def step(self) -> None:
        """One Adam step on the poses that received a gradient since the last step; clears the gradients."""
        if self._optimizer is not None:
            self._optimizer.step()
            self._optimizer.zero_grad(set_to_none=True)

    def moved(self) -> dict[int, torch.Tensor]:
        """frame index -> the final camera_from_world [4, 4] (rotation re-orthonormalised) of each view whose
        pose the optimisation moved; views that never received a step are left out. One host read."""
        movable = [(index, step) for index, step in enumerate(self._steps) if step is not None]
        if not movable:
            return {}
        with torch.no_grad():
            stepped = torch.stack([torch.cat(step) for _, step in movable]).ne(0).any(dim=1).tolist()
            return {self._frames[index]: orthonormalise(se3_exp(*step) @ self._start[index])
                    for (index, step), moved in zip(movable, stepped) if moved}
