"""The degradation then removal path: outliers fade over the mapping call and the low-opacity rule removes
them; planted floaters go, the surface stays."""

import itertools

import pytest
import torch

import wsplat
from neds_slam.configs import (DensifyConfig, MapConfig, MappingConfig, PruningConfig, ViewPruningConfig,
                               ViewPruningMethod)
from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.slam.view import View
from neds_slam.slam.back_end.mapping import Mapper
from neds_slam.slam.map.pruning import default_rules
from neds_slam.slam.map.view_pruning import OpacityFade, ViewConsistency
from tests.neds_slam.slam.map.view_pruning.walls import HEIGHT, K, WIDTH, wall_scene


def test_fade_reaches_fade_to_over_the_iterations():
    gmap = GaussianMap.from_tensors(torch.zeros(3, 3), torch.full((3,), 0.1), torch.tensor([0.9, 0.5, 0.9]),
                                    torch.zeros(3, 3))
    fade = OpacityFade.over(torch.tensor([True, True, False]), fade_to=0.001, iterations=20)
    for _ in range(20):
        fade.apply(gmap)
    assert torch.allclose(gmap.opacities, torch.tensor([0.9e-3, 0.5e-3, 0.9]), rtol=1e-3)


def test_fade_follows_compaction():
    fade = OpacityFade(torch.tensor([True, False, True, False]), 0.5)
    fade.keep(torch.tensor([False, True, True, True]))
    assert fade.mask.tolist() == [False, True, False]
    with pytest.raises(ValueError, match="fade_to"):
        OpacityFade.over(torch.ones(2, dtype=torch.bool), 0.0, 10)
    with pytest.raises(ValueError, match="fade_to"):
        OpacityFade.over(torch.ones(2, dtype=torch.bool), 1.0, 10)


def test_fade_is_finite_at_saturated_opacities():
    """A saturated opacity (logit 100) and a factor within 1e-8 of 1: log(1 - e^x) at x ~ -1e-8, where
    float32's exp rounds to 1 and log1p(-exp(x)) gives -inf (an infinite logit); log(-expm1(x)) does not."""
    gmap = GaussianMap.from_tensors(torch.zeros(2, 3), torch.full((2,), 0.1), torch.tensor([0.5, 0.5]), torch.zeros(2, 3))
    gmap.opacity_logits.copy_(torch.tensor([30.0, 100.0]))
    OpacityFade(torch.tensor([True, True]), 1.0 - 1e-8).apply(gmap)
    assert torch.isfinite(gmap.opacity_logits).all()
    assert float(gmap.opacity_logits[1]) == pytest.approx(18.42, abs=0.05)  # logit(1 - 1e-8)


def _images_of(gmap: GaussianMap, pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The map's own colour and (alpha-normalised) depth from `pose`: a frame the map explains."""
    g = gmap.render_tensors()
    out = wsplat.render(g.means, g.opacities, g.colors, pose, K.to(pose.device), WIDTH, HEIGHT, radii=g.radii)
    depth = torch.where(out.alpha > 0.5, out.depth / out.alpha.clamp_min(1e-6), torch.zeros_like(out.depth))
    return out.color.clamp(0, 1), depth


def _mapper(method: ViewPruningMethod, *, fade_to: float = 0.001, iterations: int = 10) -> Mapper:
    pruning = PruningConfig()
    return Mapper(MappingConfig(iterations=iterations), DensifyConfig(), MapConfig(), default_rules(pruning),
                  view_consistency=ViewConsistency(ViewPruningConfig(method=method, fade_to=fade_to)))


PLANTED = [(x, y) for x, y in itertools.product((-0.5, -0.25, 0.0, 0.25, 0.5), (-0.3, 0.0, 0.3))]


@pytest.mark.parametrize("fade_to", [0.001, 0.0], ids=["fade", "at_once"])
def test_planted_floaters_are_removed_and_the_surface_kept(device, fade_to):
    """15 Gaussians behind the wall, each seen from the keyframe through its own gap: a keyframe's mapping
    call removes >= 90 % of them and <= 1 % of the wall's Gaussians (the issue's target)."""
    scene = wall_scene(PLANTED, device=device)
    pose = torch.eye(4, device=device)
    color, depth = _images_of(scene.gmap, pose)
    wall_before, planted_before = int(scene.wall.sum()), int(scene.behind.sum())
    # Tag the rows through the compaction with a feature-free trick: their colours.
    scene.gmap.colors[scene.behind] = torch.tensor([1.0, 0.0, 1.0], device=device)
    view = View(frame_index=0, color=color, depth=depth, camera_from_world=pose)
    stats = _mapper(ViewPruningMethod.VCVP, fade_to=fade_to).map(scene.gmap, [view], K.to(device),
                                                                 scene_radius_m=1.5, keyframe=True)
    tagged = (scene.gmap.colors - torch.tensor([1.0, 0.0, 1.0], device=device)).abs().sum(-1) < 0.2
    planted_left = int(tagged.sum())
    wall_left = scene.gmap.num_gaussians - planted_left - stats.added
    assert stats.outliers >= planted_before
    assert planted_left <= 0.1 * planted_before
    assert wall_before - wall_left <= 0.01 * wall_before


def test_no_check_on_frames_that_are_not_keyframes(device):
    scene = wall_scene([(0.0, 0.0)], device=device)
    pose = torch.eye(4, device=device)
    color, depth = _images_of(scene.gmap, pose)
    view = View(frame_index=0, color=color, depth=depth, camera_from_world=pose)
    stats = _mapper(ViewPruningMethod.VCVP).map(scene.gmap, [view], K.to(device), 1.5, keyframe=False)
    assert stats.outliers == 0 and stats.view_check_s == 0.0
    stats = _mapper(ViewPruningMethod.VCVP).map(scene.gmap, [view], K.to(device), 1.5, keyframe=True)
    assert stats.outliers == 1 and stats.view_check_s > 0.0


def test_rcvp_removes_through_the_same_path(device):
    scene = wall_scene([(0.0, 0.0)], device=device)
    pose = torch.eye(4, device=device)
    aside = torch.eye(4, device=device)
    aside[0, 3] = -0.4  # a keyframe 0.4 m to the right, looking down +z: the gap shows it the wall behind
    color, depth = _images_of(scene.gmap, pose)
    color2, depth2 = _images_of(scene.gmap, aside)
    before = scene.gmap.num_gaussians
    window = [View(frame_index=1, color=color, depth=depth, camera_from_world=pose),
              View(frame_index=0, color=color2, depth=depth2, camera_from_world=aside)]
    stats = _mapper(ViewPruningMethod.RCVP).map(scene.gmap, window, K.to(device), 1.5, keyframe=True)
    assert stats.outliers == 1
    assert scene.gmap.num_gaussians <= before - 1 + stats.added
