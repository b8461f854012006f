"""Densification (Eq. 5): the mask picks exactly the uncovered or occluded-by-new-surface pixels, and one
Gaussian is added per masked pixel, on its back-projected depth with a one-pixel radius."""

import torch

from neds_slam.configs import DensifyConfig, DepthErrorMode, MapConfig
from neds_slam.slam.map.densify import (add_gaussians_from_pixels, backproject, densify_frame, densify_mask, depth_edges,
                              initialise_map)
from neds_slam.slam.map.gaussian_map import GaussianMap

from tests.neds_slam.slam_scenes import plane_frame


def test_mask_follows_equation_5(device):
    """Low silhouette or a render behind the surface by more than T_d is True; in front, or invalid, is not."""
    depth = torch.full((6, 8), 2.0, device=device)
    depth[5, :] = 0.0  # invalid row
    rendered_depth = depth.clone()
    alpha = torch.ones_like(depth)
    alpha[0, :2] = 0.2                      # uncovered
    rendered_depth[1, :2] = depth[1, :2] + 0.5  # render behind the measured surface: new geometry in front
    rendered_depth[2, :2] = depth[2, :2] - 0.5  # render in front of the surface: not densified
    rendered_depth[3, :2] = depth[3, :2] + 0.05  # behind, but under T_d
    alpha[5, :] = 0.0                       # uncovered but no measured depth
    config = DensifyConfig(silhouette_threshold=0.5, depth_error_threshold=0.1, depth_error_mode=DepthErrorMode.ABSOLUTE)
    mask = densify_mask(rendered_depth, alpha, depth, config)
    expected = torch.zeros_like(mask)
    expected[0, :2] = expected[1, :2] = True
    assert torch.equal(mask, expected)


def test_median_multiple_threshold(device):
    """In median mode T_d scales with the median error: a 3x outlier passes at factor 2, not at factor 4."""
    depth = torch.full((4, 4), 2.0, device=device)
    rendered = depth + 0.01
    rendered[0, 0] = 2.03
    alpha = torch.ones_like(depth)
    at = lambda factor: densify_mask(rendered, alpha, depth, DensifyConfig(depth_error_threshold=factor))  # noqa: E731
    assert at(2.0).sum() == 1 and bool(at(2.0)[0, 0])
    assert at(4.0).sum() == 0


def test_one_gaussian_per_masked_pixel(device):
    """Each masked valid pixel gets one Gaussian at its back-projected point, radius depth/focal, set opacity."""
    color, depth, K = plane_frame(device=device)
    mask = torch.zeros_like(depth, dtype=torch.bool)
    mask[10:14, 20:23] = True
    depth = depth.clone()
    depth[10, 20] = 0.0  # invalid: skipped even though masked
    gmap = GaussianMap(device=device)
    added = add_gaussians_from_pixels(gmap, color, depth, K, torch.eye(4, device=device), mask,
                                      MapConfig(initial_opacity=0.5, radius_scale=1.0))
    used = mask & (depth > 0)
    assert added == gmap.num_gaussians == int(used.sum()) == 11
    torch.testing.assert_close(gmap.means, backproject(depth, K, torch.eye(4, device=device), used))
    torch.testing.assert_close(gmap.radii, depth[used] / 50.0)
    torch.testing.assert_close(gmap.opacities, torch.full((11,), 0.5, device=device))
    torch.testing.assert_close(gmap.colors, color[used])


def test_densify_frame_fills_only_the_uncovered_half(device):
    """A map of the plane's left half gains Gaussians only on the right half, exactly as many as the mask."""
    color, depth, K = plane_frame(device=device)
    left = torch.zeros_like(depth, dtype=torch.bool)
    left[:, :32] = True
    gmap = GaussianMap(device=device)
    add_gaussians_from_pixels(gmap, color, depth, K, torch.eye(4, device=device), left, MapConfig(initial_opacity=0.9))
    before = gmap.num_gaussians
    config = DensifyConfig(silhouette_threshold=0.5)
    added = densify_frame(gmap, color, depth, K, torch.eye(4, device=device), config, MapConfig())
    assert 0 < added <= 32 * 48 and gmap.num_gaussians == before + added
    new = gmap.means[before:]
    u = new[:, 0] / new[:, 2] * 50.0 + K[0, 2]
    assert float(u.min()) > 31.0


def test_initialise_map_subsamples_pixels(device):
    """Initialisation with stride 2 puts one Gaussian on every second row and column of valid depth."""
    color, depth, K = plane_frame(device=device)
    gmap = GaussianMap(device=device)
    assert initialise_map(gmap, color, depth, K, torch.eye(4, device=device), MapConfig(init_pixel_stride=2)) == 24 * 32


def _step_frame(device):
    """(color, depth, K) of a 16 x 12 frame: a box 1 m away in columns 0-7, a wall 2 m away behind it,
    and an invalid pixel inside the wall."""
    color, _, K = plane_frame(16, 12, device=device)
    depth = torch.full((12, 16), 2.0, device=device)
    depth[:, :8] = 1.0
    depth[5, 12] = 0.0
    return color, depth, K


def test_depth_edges_mark_both_sides_of_a_step_only(device):
    _, depth, _ = _step_frame(device)
    edges = depth_edges(depth, 0.1)
    expected = torch.zeros_like(edges)
    expected[:, 7:9] = True  # the last box column and the first wall column; the hole's neighbours are not edges
    assert torch.equal(edges, expected)
    assert not bool(depth_edges(depth, 1.5).any())  # a 2x jump is within 150 %


def test_depth_edge_pixels_get_no_gaussians(device):
    """With `depth_edge_threshold` the two columns along the step get no Gaussians; without it they do."""
    color, depth, K = _step_frame(device)
    counts = []
    for threshold in (0.0, 0.1):
        gmap = GaussianMap(device=device)
        counts.append(initialise_map(gmap, color, depth, K, torch.eye(4, device=device),
                                     MapConfig(depth_edge_threshold=threshold)))
        if threshold:
            near_step = (gmap.means[:, 0] / gmap.means[:, 2] * K[0, 0] + K[0, 2]).round()
            assert not bool(((near_step == 7) | (near_step == 8)).any())
    assert counts == [12 * 16 - 1, 12 * 16 - 1 - 2 * 12]


def test_new_gaussians_carry_the_anchor_keyframe(device):
    """initialise_map and densify_frame record the given anchor on every Gaussian they add when the map has
    anchors, and add the same Gaussians as a map without anchors."""
    color, depth, K = plane_frame(device=device)
    left = torch.zeros_like(depth, dtype=torch.bool)
    left[:, :32] = True
    plain, anchored = GaussianMap(device=device), GaussianMap(device=device, with_anchors=True)
    for gmap in (plain, anchored):
        initialise_map(gmap, color, depth * left, K, torch.eye(4, device=device), MapConfig(init_pixel_stride=2), anchor=3)
        densify_frame(gmap, color, depth, K, torch.eye(4, device=device), DensifyConfig(silhouette_threshold=0.5),
                      MapConfig(), anchor=8)
    first = 24 * 16
    assert plain.anchors is None and anchored.num_gaussians == plain.num_gaussians > first
    assert anchored.anchors[:first].eq(3).all() and anchored.anchors[first:].eq(8).all()
    torch.testing.assert_close(anchored.means, plain.means)
