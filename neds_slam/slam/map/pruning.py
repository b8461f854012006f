"""Pruning: rules that mark Gaussians for removal, applied by mapping to the map with the window's context.

A rule is any callable `rule(gmap, context) -> [N] bool` (True = remove). Mapping ORs the masks of all its
rules and compacts the map once. The context carries the window's keyframes, so view-based rules such as the
paper's virtual camera view pruning (render from virtual cameras around the keyframes, read
`RenderOutput.visibility`) slot in as one more rule.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import torch

from neds_slam.configs import PruningConfig
from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.slam.view import View


@dataclass(frozen=True)
class PruningContext:
    """What a pruning rule may look at besides the map.

    Attributes:
        window: the mapping window's views (current frame first), with their estimated poses. In the final
            refinement these are all keyframes, whose images may still be in pinned host memory: a rule
            that reads them takes `view.images_to(device)` (VCVP needs only the poses).
        K: [3, 3] intrinsics in pixels.
        width, height: image size in pixels.
        scene_radius_m: the scene's scale (`pipeline.SCENE_RADIUS_PER_MAX_DEPTH`, half, of the largest
            depth of the mapped frames so far), metres.
    """

    window: Sequence[View]
    K: torch.Tensor
    width: int
    height: int
    scene_radius_m: float


class PruningRule(Protocol):
    """Marks Gaussians to remove: returns [N] bool, True = remove."""

    def __call__(self, gmap: GaussianMap, context: PruningContext) -> torch.Tensor: ...


@dataclass(frozen=True)
class LowOpacity:
    """Remove Gaussians whose opacity fell below `min_opacity` (they explain nothing any more)."""

    min_opacity: float

    def __call__(self, gmap: GaussianMap, context: PruningContext) -> torch.Tensor:
        return gmap.opacities < self.min_opacity


@dataclass(frozen=True)
class OverLarge:
    """Remove Gaussians whose radius exceeds `scene_fraction` x the scene radius (smeared blobs)."""

    scene_fraction: float

    def __call__(self, gmap: GaussianMap, context: PruningContext) -> torch.Tensor:
        return gmap.radii > self.scene_fraction * context.scene_radius_m


def default_rules(config: PruningConfig) -> list[PruningRule]:
    """The base system's rules: low opacity and (when enabled) over-large Gaussians."""
    rules: list[PruningRule] = [LowOpacity(config.min_opacity)]
    if config.max_radius_scene_fraction > 0:
        rules.append(OverLarge(config.max_radius_scene_fraction))
    return rules


def marked(gmap: GaussianMap, rules: Sequence[PruningRule], context: PruningContext) -> torch.Tensor:
    """[N] bool, the union of what every rule marks for removal."""
    remove = torch.zeros(gmap.num_gaussians, dtype=torch.bool, device=gmap.device)
    for rule in rules:
        mask = rule(gmap, context)
        if mask.shape != remove.shape:
            raise ValueError(f"pruning rule {rule!r}: expected a [{gmap.num_gaussians}] mask, got {list(mask.shape)}")
        remove |= mask
    return remove


def prune(gmap: GaussianMap, rules: Sequence[PruningRule], context: PruningContext) -> int:
    """Apply every rule, remove the union of what they mark; returns how many Gaussians were removed."""
    if gmap.num_gaussians == 0 or not rules:
        return 0
    return gmap.remove(marked(gmap, rules, context))
