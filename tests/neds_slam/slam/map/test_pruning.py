"""Pruning rules and the hook that applies them to the map with the window's context."""

import torch

from neds_slam.configs import PruningConfig
from neds_slam.slam.map.gaussian_map import GaussianMap
from neds_slam.slam.map.pruning import LowOpacity, OverLarge, PruningContext, default_rules, prune


def _map(device) -> GaussianMap:
    opacities = torch.tensor([0.9, 0.001, 0.5, 0.9], device=device)
    radii = torch.tensor([0.01, 0.01, 0.5, 0.02], device=device)
    return GaussianMap.from_tensors(torch.zeros(4, 3, device=device), radii, opacities, torch.zeros(4, 3, device=device))


def _context(device, radius: float = 2.0) -> PruningContext:
    return PruningContext(window=(), K=torch.eye(3, device=device), width=8, height=6, scene_radius_m=radius)


def test_rules_mark_what_they_say(device):
    """LowOpacity marks the faint Gaussian, OverLarge the one above the scene fraction."""
    gmap = _map(device)
    assert LowOpacity(0.005)(gmap, _context(device)).tolist() == [False, True, False, False]
    assert OverLarge(0.1)(gmap, _context(device)).tolist() == [False, False, True, False]


def test_prune_removes_the_union(device):
    """prune removes every Gaussian any rule marks and keeps the rest in order."""
    gmap = _map(device)
    removed = prune(gmap, default_rules(PruningConfig(min_opacity=0.005, max_radius_scene_fraction=0.1)), _context(device))
    assert removed == 2 and gmap.num_gaussians == 2
    torch.testing.assert_close(gmap.radii, torch.tensor([0.01, 0.02], device=device))


def test_custom_rule_sees_the_context(device):
    """A user rule (the VCVP slot) receives the map and the window context and its mask is applied."""
    seen = {}

    def every_other(gmap, context):
        seen["radius"] = context.scene_radius_m
        return torch.arange(gmap.num_gaussians, device=gmap.device) % 2 == 1

    gmap = _map(device)
    assert prune(gmap, [every_other], _context(device, radius=3.5)) == 2
    assert seen["radius"] == 3.5 and gmap.num_gaussians == 2
