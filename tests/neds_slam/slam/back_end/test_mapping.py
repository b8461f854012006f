"""Mapping: from an empty map one frame is reproduced to high PSNR; the pruning hook runs on the window."""

import pytest
import torch

import wsplat
from neds_slam.configs import DensifyConfig, LearningRates, MapConfig, MappingConfig
from neds_slam.evaluation.image import psnr
from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.slam.view import View
from neds_slam.slam.back_end.mapping import Mapper

from tests.neds_slam.slam_scenes import plane_frame


def _render(gmap, pose, K, width=64, height=48):
    g = gmap.render_tensors()
    return wsplat.render(g.means, g.opacities, g.colors, pose, K, width, height, radii=g.radii)


@pytest.mark.parametrize("depth_noise_weighting", [False, True], ids=["plain", "depth_noise_weighted"])
def test_empty_map_reproduces_frame(device, depth_noise_weighting):
    """Densify + 60 mapping iterations from nothing give PSNR > 32 dB and depth L1 < 1 cm on the frame
    (also with the depth residuals weighted by (median / z)^2)."""
    color, depth, K = plane_frame(device=device)
    pose = torch.eye(4, device=device)
    gmap = GaussianMap(device=device)
    config = MappingConfig(iterations=60, lr=LearningRates(means=0.001, log_radii=0.005, colors=0.005),
                           depth_noise_weighting=depth_noise_weighting)
    mapper = Mapper(config, DensifyConfig(), MapConfig(radius_scale=0.5, initial_opacity=0.9))
    stats = mapper.map(gmap, [View(frame_index=0, color=color, depth=depth, camera_from_world=pose)], K,
                       scene_radius_m=1.3)
    assert stats.added == 64 * 48 and stats.iterations == 60
    out = _render(gmap, pose, K)
    assert psnr(out.color.clamp(0, 1), color) > 32.0
    assert float((out.depth - depth).abs().mean()) < 0.01


def test_mapping_improves_over_initialisation(device):
    """The optimisation lowers the frame's photometric error below that of the fresh Gaussians."""
    color, depth, K = plane_frame(device=device)
    pose = torch.eye(4, device=device)
    view = View(frame_index=0, color=color, depth=depth, camera_from_world=pose)
    errors = []
    for iterations in (0, 20):
        gmap = GaussianMap(device=device)
        Mapper(MappingConfig(iterations=iterations), DensifyConfig(), MapConfig()).map(gmap, [view], K, 1.3)
        errors.append(float((_render(gmap, pose, K).color - color).abs().mean()))
    assert errors[1] < 0.7 * errors[0]


def test_pruning_hook_acts_on_the_window(device):
    """Each pruning rule is called with the window's views, and what it marks is removed from the map."""
    color, depth, K = plane_frame(device=device)
    calls = []

    def drop_left_column(gmap, context):
        calls.append([view.frame_index for view in context.window])
        u = gmap.means[:, 0] / gmap.means[:, 2] * 50.0 + K[0, 2]
        return u < 0.5

    window = [View(frame_index=index, color=color, depth=depth, camera_from_world=torch.eye(4, device=device))
              for index in (3, 0)]
    gmap = GaussianMap(device=device)
    stats = Mapper(MappingConfig(iterations=2, prune_every=1), DensifyConfig(), MapConfig(), rules=[drop_left_column]).map(
        gmap, window, K, 1.3)
    assert calls and all(c == [3, 0] for c in calls)
    assert len(calls) == 2  # once mid-optimisation (prune_every=1, before the last iteration), once after
    assert stats.pruned == 48 and gmap.num_gaussians == 64 * 48 - 48


def test_final_refinement_runs_over_the_keyframes(device):
    """refine() runs mapping.final_iterations over the keyframes without adding Gaussians, lowering the error."""
    color, depth, K = plane_frame(device=device)
    pose = torch.eye(4, device=device)
    gmap = GaussianMap(device=device)
    mapper = Mapper(MappingConfig(iterations=0, final_iterations=30), DensifyConfig(), MapConfig())
    view = View(frame_index=0, color=color, depth=depth, camera_from_world=pose)
    mapper.map(gmap, [view], K, 1.3)
    before = float((_render(gmap, pose, K).color - color).abs().mean())
    count = gmap.num_gaussians
    stats = mapper.refine(gmap, [view], K, 1.3)
    assert stats.iterations == 30 and stats.added == 0 and gmap.num_gaussians <= count
    assert float((_render(gmap, pose, K).color - color).abs().mean()) < 0.8 * before


def test_reset_adam_per_call_starts_each_call_from_fresh_moments(device):
    """With mapping.reset_adam_per_call the second call's first step is a fresh Adam step (lr-sized, in
    the gradient's sign) whatever the first call left in the moments; without it the moments carry over."""
    from dataclasses import replace

    color, depth, K = plane_frame(device=device)
    view = View(frame_index=0, color=color, depth=depth, camera_from_world=torch.eye(4, device=device))
    config = MappingConfig(iterations=5)
    gmap = GaussianMap(device=device)
    Mapper(config, DensifyConfig(), MapConfig()).map(gmap, [view], K, 1.3)
    assert float(gmap._store["adam_step"][: gmap.num_gaussians].min()) == 5.0
    gmap.reset_optimizer()
    n = gmap.num_gaussians
    assert float(gmap._store["adam_step"][:n].abs().max()) == 0.0
    assert float(gmap._store["exp_avg/means"][:n].abs().max()) == 0.0
    carried = GaussianMap(device=device)
    fresh = GaussianMap(device=device)
    for target, reset in ((carried, False), (fresh, True)):
        mapper = Mapper(replace(config, reset_adam_per_call=reset), DensifyConfig(), MapConfig())
        mapper.map(target, [view], K, 1.3)
        mapper.map(target, [view], K, 1.3, iterations=1)
    steps = lambda m: float(m._store["adam_step"][: m.num_gaussians].max())  # noqa: E731
    assert steps(carried) == 6.0 and steps(fresh) == 1.0
