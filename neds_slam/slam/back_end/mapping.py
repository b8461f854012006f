"""Mapping: grow the map where the current frame shows something new, find view-inconsistent outliers when
the frame becomes a keyframe (VCVP / RCVP), optimise the map over the keyframe window while those outliers
fade (and, with `mapping.poses.enabled`, the window's poses with it: bundle adjustment over the window),
then prune it through the pruning rules.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Collection, Protocol, Sequence

import torch

import wsplat
from neds_slam.configs import DensifyConfig, MapConfig, MappingConfig
from neds_slam.slam.map.densify import densify_frame
from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.slam.view import View
from neds_slam.slam.fused import fused_mapping_loss
from neds_slam.slam.losses import depth_noise_weights, mapping_loss
from neds_slam.slam.map.pruning import PruningContext, PruningRule, marked, prune
from neds_slam.common.timing import synchronized_now
from neds_slam.slam.map.view_pruning import OpacityFade, ViewConsistency
from neds_slam.slam.back_end.window_poses import WindowPoses


class SemanticTerm(Protocol):
    """The semantic part of the mapping loss (Eq. 8's lambda_s L_s; neds_slam.semantics.SemanticSystem)."""

    def mapping_term(self, rendered: torch.Tensor, labels: torch.Tensor, alpha: torch.Tensor | None = None) -> torch.Tensor:
        """The weighted term for one view: rendered features [H, W, D], head labels [H, W] int64, the
        render's alpha [H, W]."""
        ...

    def after_mapping_step(self) -> None:
        """Called after each map update (the decoder's own optimiser step)."""
        ...


@dataclass(frozen=True)
class MappingStats:
    """What one mapping call did.

    Attributes:
        added: Gaussians added by densification.
        pruned: Gaussians removed by the pruning rules.
        iterations: optimisation iterations run.
        loss: the last iteration's loss (Python float; NaN when no iteration ran).
        outliers: Gaussians the view-consistency test found (faded, then pruned); 0 when it did not run.
        view_check_s: seconds of that test (its visibility passes), device-synchronised; 0 when it did not run.
        densify_s: seconds of the densification, device-synchronised.
        moved_poses: frame index -> the new camera_from_world [4, 4] of each window view whose pose the
            optimisation moved (empty with `mapping.poses` off).
    """

    added: int
    pruned: int
    iterations: int
    loss: float
    outliers: int = 0
    view_check_s: float = 0.0
    densify_s: float = 0.0
    moved_poses: dict[int, torch.Tensor] = field(default_factory=dict)


def optimise_map(gmap: GaussianMap, window: Sequence[View], K: torch.Tensor, config: MappingConfig, *,
                 generator: torch.Generator, rules: Sequence[PruningRule] = (),
                 context: PruningContext | None = None, semantics: SemanticTerm | None = None,
                 fade: OpacityFade | None = None, poses: WindowPoses | None = None) -> tuple[torch.Tensor, int]:
    """`config.iterations` Adam steps on the map against views drawn from the window (and on the window's
    movable poses with `poses`; the views' own poses otherwise).

    The first iteration uses the window's first view (the current frame); later ones draw uniformly. With
    `config.prune_every > 0` the rules also run every that many iterations.

    Args:
        gmap: the map, optimised in place.
        window: the views to fit, current frame first.
        K: [3, 3] intrinsics in pixels.
        config: iterations, learning rates and loss weights.
        generator: CPU generator for the view draws.
        rules, context: pruning applied mid-optimisation (see `prune_every`).
        semantics: adds its term on the rendered features of views that carry head labels.
        fade: outliers whose opacity fades after every step (view-consistency pruning).
        poses: the window's poses, stepped with the map (their gradients come from the same renders);
            `poses.moved()` has the result. None: the views' poses are fixed.

    Returns:
        (the last loss as a 0-d tensor on the map's device, Gaussians pruned mid-optimisation).
    """
    lrs = config.lr.as_dict()
    if config.reset_adam_per_call:
        gmap.reset_optimizer()
    last_loss = torch.full((), float("nan"), device=gmap.device)
    pruned = 0
    params = gmap.leaf_parameters()
    # The fused loss saves ~100 small launches on a GPU; on the CPU torch's multi-threaded operations
    # are faster than Warp's one-thread kernels (10.5 vs 16.3 ms at 240 x 180), and both are the same loss.
    loss_fn = fused_mapping_loss if gmap.device.type == "cuda" else mapping_loss
    for iteration in range(config.iterations):
        if gmap.num_gaussians == 0:
            break
        index = 0 if iteration == 0 else int(torch.randint(len(window), (1,), generator=generator))
        view = window[index].images_to(gmap.device)  # the final refinement draws keyframes straight from host memory
        height, width = view.depth.shape
        camera_from_world = view.camera_from_world if poses is None else poses.camera_from_world(index)
        g = gmap.render_from_parameters(params)
        out = wsplat.render(g.means, g.opacities, g.colors, camera_from_world, K, width, height, radii=g.radii,
                            features=g.features)
        rendered_depth, target_depth = out.depth, view.depth
        if config.depth_noise_weighting:  # as in tracking: the weights ride on both depths
            weights = depth_noise_weights(view.depth)
            rendered_depth, target_depth = out.depth * weights, view.depth * weights
        loss = loss_fn(out.color, rendered_depth, view.color, target_depth, color_weight=config.color_weight,
                       depth_weight=config.depth_weight, l1_weight=config.ssim_lambda)
        if semantics is not None and view.labels is not None and out.features is not None:
            loss = loss + semantics.mapping_term(out.features, view.labels, out.alpha)
        loss.backward()
        gmap.adam_step({name: p.grad for name, p in params.items()}, lrs)
        if poses is not None:
            poses.step()
        if fade is not None:
            fade.apply(gmap)
        if semantics is not None:
            semantics.after_mapping_step()
        last_loss = loss.detach()
        if config.prune_every and context is not None and (iteration + 1) % config.prune_every == 0 \
                and iteration + 1 < config.iterations:
            remove = marked(gmap, rules, context)
            pruned += gmap.remove(remove)
            if fade is not None:
                fade.keep(~remove)
            params = gmap.leaf_parameters()
        else:
            for p in params.values():
                p.grad = None
    return last_loss, pruned


@dataclass
class Mapper:
    """Densify, optimise and prune the map for one mapped frame.

    Args:
        mapping: the optimisation settings.
        densify: Eq. 5's thresholds.
        map_config: new Gaussians' opacity and radius.
        rules: pruning rules run on the window after the optimisation (and every `mapping.prune_every`).
        seed: seed of the window draws.
        semantics: the semantic loss term, or None without semantics.
        view_consistency: VCVP / RCVP, run when the mapped frame becomes a keyframe, or None.
    """

    mapping: MappingConfig
    densify: DensifyConfig
    map_config: MapConfig
    rules: Sequence[PruningRule] = ()
    seed: int = 0
    semantics: SemanticTerm | None = None
    view_consistency: ViewConsistency | None = None
    generator: torch.Generator = field(init=False)

    def __post_init__(self) -> None:
        self.generator = torch.Generator().manual_seed(self.seed)

    def map(self, gmap: GaussianMap, window: Sequence[View], K: torch.Tensor, scene_radius_m: float, *,
            iterations: int | None = None, keyframe: bool = False,
            on_densified: Callable[[GaussianMap], None] | None = None,
            fixed_frames: Collection[int] = (), anchor: int | None = None) -> MappingStats:
        """Densify from the window's first view (the current frame), find the view-inconsistent outliers
        when it becomes a keyframe, optimise over the window while they fade, prune.

        Args:
            gmap: the map, changed in place.
            window: views with their estimated poses, current frame first.
            K: [3, 3] intrinsics in pixels.
            scene_radius_m: the scene's scale for size-based pruning, metres.
            iterations: overrides `mapping.iterations` for this call (the first frame's longer fit).
            keyframe: the current frame becomes a keyframe after this call (decided before mapping, so
                that view-consistency pruning runs on keyframes only).
            on_densified: called with the map once the current frame's Gaussians are added, before the
                optimisation (the concurrent loop starts the next frame's tracking there).
            fixed_frames: frame indices whose poses stay put when `mapping.poses` is on (the run's first
                keyframe, which fixes the world); the window's other poses move with the map.
            anchor: the frame index of the keyframe the new Gaussians belong to (loop closure moves them
                with it), or None.
        """
        if not window:
            raise ValueError("window: needs at least the current view")
        current = window[0]
        start = synchronized_now(gmap.device)
        added = densify_frame(gmap, current.color, current.depth, K, current.camera_from_world, self.densify,
                              self.map_config, current.labels, current.codes, anchor=anchor)
        densify_s = synchronized_now(gmap.device) - start
        if on_densified is not None:
            on_densified(gmap)
        height, width = current.depth.shape
        context = PruningContext(window, K, width, height, scene_radius_m)
        config = self.mapping if iterations is None else replace(self.mapping, iterations=iterations)
        fade, outliers, check_s, removed_at_once = None, 0, 0.0, 0
        if keyframe and self.view_consistency is not None and self.view_consistency.enabled:
            fade, outliers, check_s, removed_at_once = self._check_views(gmap, window, K, width, height,
                                                                         config.iterations)
        poses = WindowPoses(window, fixed_frames, config.poses) if config.poses.enabled else None
        loss, pruned = optimise_map(gmap, window, K, config, generator=self.generator, rules=self.rules,
                                    context=context, semantics=self.semantics, fade=fade, poses=poses)
        moved = {} if poses is None else poses.moved()
        if moved:  # the pruning rules judge the window at its new poses
            context = PruningContext([replace(v, camera_from_world=moved.get(v.frame_index, v.camera_from_world))
                                      for v in window], K, width, height, scene_radius_m)
        pruned += prune(gmap, self.rules, context) + removed_at_once
        return MappingStats(added, pruned, config.iterations, float(loss), outliers, check_s, densify_s, moved)

    def _check_views(self, gmap: GaussianMap, window: Sequence[View], K: torch.Tensor, width: int, height: int,
                     iterations: int) -> tuple[OpacityFade | None, int, float, int]:
        """The view-consistency test on the window: (the fade of its outliers, or None when they were
        removed at once or there are none; how many; the test's seconds; how many were removed at once)."""
        start = synchronized_now(gmap.device)
        outliers = self.view_consistency.outliers(gmap, window, K, width, height)
        count = int(outliers.sum())
        seconds = synchronized_now(gmap.device) - start
        fade_to = self.view_consistency.config.fade_to
        if count == 0:
            return None, 0, seconds, 0
        if fade_to == 0.0 or iterations == 0:
            return None, count, seconds, gmap.remove(outliers)
        return OpacityFade.over(outliers, fade_to, iterations), count, seconds, 0

    def refine(self, gmap: GaussianMap, keyframes: Sequence[View], K: torch.Tensor, scene_radius_m: float) -> MappingStats:
        """`mapping.final_iterations` more iterations over all keyframes (no densification), then prune."""
        iterations = self.mapping.final_iterations
        if iterations <= 0 or not keyframes:
            return MappingStats(0, 0, 0, float("nan"))
        height, width = keyframes[0].depth.shape
        context = PruningContext(keyframes, K, width, height, scene_radius_m)
        config = replace(self.mapping, iterations=iterations)
        loss, pruned = optimise_map(gmap, keyframes, K, config, generator=self.generator, rules=self.rules, context=context,
                                    semantics=self.semantics)
        pruned += prune(gmap, self.rules, context)
        return MappingStats(0, pruned, iterations, float(loss))
