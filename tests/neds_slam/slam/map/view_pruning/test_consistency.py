"""The view-consistency outlier test (VCVP and RCVP) on hand-built maps."""

import math

import pytest
import torch

from neds_slam.configs import ViewPruningConfig, ViewPruningMethod, VirtualViews
from neds_slam.common.poses import look_at
from neds_slam.slam.map.view_pruning import ViewConsistency, inconsistent, judging_mask
from tests.neds_slam.slam.map.view_pruning.walls import HEIGHT, K, WALL_Z, WIDTH, view, wall_scene


def _vcvp(views=VirtualViews.C, **kwargs) -> ViewConsistency:
    return ViewConsistency(ViewPruningConfig(method=ViewPruningMethod.VCVP, virtual_views=views, **kwargs))


def test_inconsistent_needs_seen_judged_and_hidden_everywhere_judged():
    seen = torch.tensor([0.5, 0.5, 0.5, 0.05, 0.5])
    weights = torch.tensor([[0.04, 0.5, 0.0, 0.0, 0.0],
                            [0.0, 0.0, 0.3, 0.0, 0.0]])
    judged = torch.tensor([[True, True, True, True, False],
                           [True, True, False, True, False]])
    # 0: below a tenth of its real weight in both judging views -> outlier; 1: seen by the first; 2: seen only where not judged
    # counts as hidden; 3: not seen by the real view; 4: judged by no view.
    got = inconsistent(seen, weights, judged, visible_weight=0.1, hidden_fraction=0.1)
    assert got.tolist() == [True, False, True, False, False]


def test_judging_mask_is_in_front_and_inside_the_shrunk_frame():
    means = torch.tensor([[0.0, 0.0, 2.0], [0.0, 0.0, -2.0], [0.79, 0.0, 2.0], [0.70, 0.0, 2.0]])
    # x = 0.79 m at 2 m projects to u = 47.5 + 120 * 0.395 = 94.9: inside the image, outside a 2 % margin.
    mask = judging_mask(means, torch.eye(4)[None], K, WIDTH, HEIGHT, frame_margin=0.02)
    assert mask[0].tolist() == [True, False, False, True]
    assert judging_mask(means, torch.eye(4)[None], K, WIDTH, HEIGHT, 0.0)[0].tolist() == [True, False, True, True]


@pytest.mark.parametrize("views", list(VirtualViews))
def test_vcvp_flags_the_gaussian_behind_a_gap_and_nothing_of_the_wall(device, views):
    """Seen from the keyframe straight through the gap; each orbited camera looks at the wall beside it."""
    scene = wall_scene([(0.0, 0.0)], device=device)
    found = _vcvp(views).outliers(scene.gmap, [view(torch.eye(4), device=device)], K.to(device), WIDTH, HEIGHT)
    assert found[scene.behind].all()
    assert not found[scene.wall].any()


def test_vcvp_keeps_a_gaussian_the_virtual_views_see(device):
    """The same Gaussian in front of the wall is seen from every virtual view: not an outlier."""
    scene = wall_scene([(0.0, 0.0)], device=device, behind_z=1.5)
    found = _vcvp().outliers(scene.gmap, [view(torch.eye(4), device=device)], K.to(device), WIDTH, HEIGHT)
    assert not found.any()


def test_vcvp_with_too_small_an_angle_still_sees_through_the_gap(device):
    """At 1 degree the orbited cameras still look through the gap: the test then finds nothing (theta matters)."""
    scene = wall_scene([(0.0, 0.0)], device=device)
    found = _vcvp(theta_deg=1.0).outliers(scene.gmap, [view(torch.eye(4), device=device)], K.to(device), WIDTH, HEIGHT)
    assert not found.any()


def _keyframe_looking_through_the_gap_from(eye_x: float, device) -> object:
    eye = torch.tensor([eye_x, 0.0, 0.0])
    return view(look_at(eye, torch.tensor([0.0, 0.0, WALL_Z])), index=1, device=device)


def test_rcvp_flags_what_no_other_real_keyframe_sees(device):
    """Against a keyframe 0.4 m to the side (looking at the same spot) the Gaussian behind the gap is
    hidden: RCVP flags it; against one that also looks straight through the gap it does not."""
    scene = wall_scene([(0.0, 0.0)], device=device)
    rcvp = ViewConsistency(ViewPruningConfig(method=ViewPruningMethod.RCVP))
    current = view(torch.eye(4), device=device)
    aside = rcvp.outliers(scene.gmap, [current, _keyframe_looking_through_the_gap_from(0.4, device)], K.to(device),
                          WIDTH, HEIGHT)
    assert aside[scene.behind].all() and not aside[scene.wall].any()
    behind_it = view(torch.eye(4, device=device) @ _shift_z(-0.3, device), index=1, device=device)
    same_line = rcvp.outliers(scene.gmap, [current, behind_it], K.to(device), WIDTH, HEIGHT)
    assert not same_line.any()
    assert not rcvp.outliers(scene.gmap, [current], K.to(device), WIDTH, HEIGHT).any()  # nothing to check against


def _shift_z(dz: float, device) -> torch.Tensor:
    """camera_from_world of a camera moved by -dz along z relative to the identity (so it sits behind)."""
    t = torch.eye(4, device=device)
    t[2, 3] = -dz
    return t


def test_method_none_finds_nothing():
    scene = wall_scene([(0.0, 0.0)])
    none = ViewConsistency(ViewPruningConfig())
    assert not none.enabled
    assert not none.outliers(scene.gmap, [view(torch.eye(4))], K, WIDTH, HEIGHT).any()


def test_only_the_first_keyframes_of_the_window_are_checked():
    """The second gap's Gaussian sits straight behind it for a keyframe at x = 0.5 m (looking down +z) and
    behind the wall for the current view at the origin: found with keyframes=2, not with keyframes=1."""
    scene = wall_scene([(0.0, 0.0), (0.5, 0.0)])
    second = torch.nonzero(scene.behind)[1, 0]
    scene.gmap.means[second] = torch.tensor([0.5, 0.0, 3.0])
    current = view(torch.eye(4))
    other = view(_shift_x(-0.5), index=1)  # a camera at x = +0.5 m
    one = _vcvp(keyframes=1).outliers(scene.gmap, [current, other], K, WIDTH, HEIGHT)
    two = _vcvp(keyframes=2).outliers(scene.gmap, [current, other], K, WIDTH, HEIGHT)
    assert one[scene.behind].tolist() == [True, False]
    assert two[scene.behind].tolist() == [True, True]
    assert not two[scene.wall].any()


def _shift_x(dx: float) -> torch.Tensor:
    t = torch.eye(4)
    t[0, 3] = dx
    return t


def test_judging_and_visibility_in_chunks_agree_with_one_pass(monkeypatch):
    """The camera chunks (for memory) change nothing: the same mask and the same outliers."""
    import neds_slam.slam.map.view_pruning.consistency as consistency

    scene = wall_scene([(0.0, 0.0), (0.3, 0.2)])
    window = [view(torch.eye(4)), view(_shift_x(-0.3), index=1)]
    cameras = torch.stack([torch.eye(4), _shift_x(-0.3), _shift_x(0.2)])
    whole_mask = judging_mask(scene.gmap.means, cameras, K, WIDTH, HEIGHT, 0.02)
    whole = _vcvp(keyframes=2).outliers(scene.gmap, window, K, WIDTH, HEIGHT)
    monkeypatch.setattr(consistency, "MAX_JUDGED_POINTS", scene.gmap.num_gaussians)  # one camera at a time
    monkeypatch.setattr(consistency, "MAX_CAMERA_GAUSSIANS", 2 * scene.gmap.num_gaussians)  # two cameras a call
    assert torch.equal(judging_mask(scene.gmap.means, cameras, K, WIDTH, HEIGHT, 0.02), whole_mask)
    assert torch.equal(_vcvp(keyframes=2).outliers(scene.gmap, window, K, WIDTH, HEIGHT), whole)
    assert whole.any()
