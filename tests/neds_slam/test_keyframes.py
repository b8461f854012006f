"""Keyframe window selection by overlap: back-projected pixels of the current frame counted per keyframe."""

import torch

from neds_slam.configs import KeyframeConfig
from neds_slam.keyframes import KeyframeStore, View, overlap_counts
from neds_slam.poses import look_at

from tests.neds_slam.slam_scenes import plane_frame


def _camera(x: float, z_target: float = 2.0, device="cpu"):
    """A camera at (x, 0, 0) looking along +z (or -z when z_target < 0)."""
    return look_at(torch.tensor([x, 0.0, 0.0], device=device), torch.tensor([x, 0.0, z_target], device=device))


def test_overlap_counts_inside_and_in_front(device):
    """Points ahead of a camera count when they project inside its image; behind or outside do not."""
    K = torch.tensor([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]], device=device)
    points = torch.tensor([[0.0, 0.0, 2.0], [0.0, 0.0, -2.0], [5.0, 0.0, 2.0]], device=device)
    poses = torch.stack([torch.eye(4, device=device), _camera(0.0, z_target=-2.0, device=device)])
    assert overlap_counts(points, poses, K, 64, 48).tolist() == [1, 1]
    assert overlap_counts(points[:1], poses[1:], K, 64, 48).tolist() == [0]


def test_window_prefers_overlap_and_keeps_latest(device):
    """The window is current first, then overlapping keyframes by overlap, then the latest; none that see nothing."""
    color, depth, K = plane_frame(device=device)
    store = KeyframeStore(KeyframeConfig(every=1, window_size=4, overlap_samples=500))
    poses = {0: _camera(0.6), 1: _camera(0.0, z_target=-2.0), 2: _camera(1.5), 3: _camera(0.1), 4: _camera(5.0)}
    for index, pose in poses.items():
        store.add(View(index, color, depth, pose.to(device)))
    current = View(9, color, depth, torch.eye(4, device=device))
    window = store.select_window(current, K)
    indices = [view.frame_index for view in window]
    assert indices[0] == 9 and indices[-1] == 4  # the latest keyframe is always in
    assert indices[1:3] == [3, 0]                  # best overlap first, at most window_size - 2 of them
    assert 1 not in indices


def test_first_frame_window_is_itself(device):
    """With no keyframes yet the window holds only the current view."""
    color, depth, K = plane_frame(device=device)
    store = KeyframeStore(KeyframeConfig())
    assert [v.frame_index for v in store.select_window(View(0, color, depth, torch.eye(4, device=device)), K)] == [0]
    assert store.is_keyframe(0) and not store.is_keyframe(1)
