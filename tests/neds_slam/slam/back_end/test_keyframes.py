"""Keyframe window selection by overlap: back-projected pixels of the current frame counted per keyframe."""

import pytest
import torch

from neds_slam.configs import KeyframeConfig
from neds_slam.slam.back_end.keyframes import KeyframeStore, View, overlap_counts
from neds_slam.common.poses import look_at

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
        store.add(View(frame_index=index, color=color, depth=depth, camera_from_world=pose.to(device)))
    current = View(frame_index=9, color=color, depth=depth, camera_from_world=torch.eye(4, device=device))
    window = store.select_window(current, K)
    indices = [view.frame_index for view in window]
    assert indices[0] == 9 and indices[-1] == 4  # the latest keyframe is always in
    assert indices[1:3] == [3, 0]                  # best overlap first, at most window_size - 2 of them
    assert 1 not in indices


def test_first_frame_window_is_itself(device):
    """With no keyframes yet the window holds only the current view."""
    color, depth, K = plane_frame(device=device)
    store = KeyframeStore(KeyframeConfig())
    current = View(frame_index=0, color=color, depth=depth, camera_from_world=torch.eye(4, device=device))
    assert [v.frame_index for v in store.select_window(current, K)] == [0]
    assert store.is_keyframe(0) and not store.is_keyframe(1)


@pytest.mark.parametrize("keep_on_device", [False, True])
def test_keyframe_images_wait_on_the_host_and_windows_bring_them_back(device, keep_on_device):
    """Keyframes' images live in (pinned) host memory unless keep_on_device; a window's views are on the
    current frame's device with the same pixels, whichever way they were stored."""
    color, depth, K = plane_frame(device=device)
    store = KeyframeStore(KeyframeConfig(every=1, window_size=4, keep_on_device=keep_on_device))
    for index, x in enumerate((0.0, 0.05, 0.1)):
        store.add(View(frame_index=index, color=color + index, depth=depth,
                       camera_from_world=_camera(x, device=device)))
    stored = {kf.depth.device.type for kf in store.keyframes}
    assert stored == ({device.type} if keep_on_device else {"cpu"})
    if device.type == "cuda" and not keep_on_device:
        assert all(kf.color.is_pinned() for kf in store.keyframes)
    current = View(frame_index=3, color=color, depth=depth, camera_from_world=_camera(0.02, device=device))
    window = store.select_window(current, K)
    assert len(window) > 1
    for view in window:
        assert view.color.device == device and view.depth.device == device
        expected = color + (view.frame_index if view.frame_index < 3 else 0)
        assert torch.equal(view.color, expected) and torch.equal(view.depth, depth)


def test_a_view_moves_every_image_field_and_keeps_its_pose():
    """images_to moves colour, depth, labels and codes (every field but the index and the pose), and a
    View is built by keyword only, so that a new per-frame field cannot shift the others."""
    color, depth, _ = plane_frame()
    labels = torch.ones(depth.shape, dtype=torch.int64)
    codes = torch.zeros(*depth.shape, 4)
    view = View(frame_index=2, color=color, depth=depth, camera_from_world=torch.eye(4), labels=labels, codes=codes)
    assert list(view.images()) == ["color", "depth", "labels", "codes"]
    moved = view.images_to(torch.device("meta"))  # a device without memory: only where each tensor lives changes
    assert {image.device.type for image in moved.images().values()} == {"meta"}
    assert moved.camera_from_world.device.type == "cpu" and moved.frame_index == 2
    kept = view.images_to_host()  # a CPU view keeps its images and drops its codes
    assert kept.labels is labels and kept.codes is None
    with pytest.raises(TypeError):
        View(2, color, depth, torch.eye(4))


def _flat_wall(device):
    """A frame of a wall 2 m ahead filling the image (every pixel valid), and its K."""
    color, _, K = plane_frame(device=device)
    return color, torch.full(color.shape[:2], 2.0, device=device), K


def _turning_path(device, slow: int = 15, fast: int = 15):
    """camera_from_world of a camera that first slides 1 cm a frame, then turns 6 degrees a frame."""
    poses = []
    for i in range(slow):
        poses.append(_camera(0.01 * i, device=device))
    for j in range(1, fast + 1):
        angle = torch.tensor(6.0 * j * torch.pi / 180.0)
        target = torch.tensor([0.01 * (slow - 1) + 2.0 * torch.sin(angle), 0.0, 2.0 * torch.cos(angle)], device=device)
        poses.append(look_at(torch.tensor([0.01 * (slow - 1), 0.0, 0.0], device=device), target))
    return poses


def _keyframes_along(store: KeyframeStore, poses, color, depth, K) -> list[int]:
    chosen = []
    for number, pose in enumerate(poses):
        view = View(frame_index=number, color=color, depth=depth, camera_from_world=pose)
        if store.is_keyframe(number, view, K):
            store.add(view)
            chosen.append(number)
    return chosen


def test_covisibility_keyframes_come_faster_where_the_camera_turns(device):
    """By covisibility, a camera sliding 1 cm a frame gets a keyframe only at the maximum gap, and one turning
    6 degrees a frame gets one every few frames; the interval clock places them evenly either way."""
    color, depth, K = _flat_wall(device)
    poses = _turning_path(device)
    covisible = KeyframeStore(KeyframeConfig(mode="covisibility", min_overlap=0.85, max_gap=10, overlap_samples=800))
    chosen = _keyframes_along(covisible, poses, color, depth, K)
    slow, fast = [n for n in chosen if n < 15], [n for n in chosen if n >= 15]
    assert slow == [0, 10]
    assert len(fast) >= 5 and max(b - a for a, b in zip(fast, fast[1:])) <= 3
    clock = _keyframes_along(KeyframeStore(KeyframeConfig(every=5)), poses, color, depth, K)
    assert clock == [0, 5, 10, 15, 20, 25]


def test_a_frame_the_last_keyframe_cannot_see_is_a_keyframe(device):
    """Covisibility mode: a frame looking away from the last keyframe's view shares nothing with it."""
    color, depth, K = _flat_wall(device)
    store = KeyframeStore(KeyframeConfig(mode="covisibility"))
    store.add(View(frame_index=0, color=color, depth=depth, camera_from_world=_camera(0.0, device=device)))
    away = View(frame_index=1, color=color, depth=depth, camera_from_world=_camera(0.0, z_target=-2.0, device=device))
    same = View(frame_index=1, color=color, depth=depth, camera_from_world=_camera(0.0, device=device))
    assert store.covisible_fraction(away, K) == 0.0 and store.is_keyframe(1, away, K)
    assert store.covisible_fraction(same, K) == 1.0 and not store.is_keyframe(1, same, K)
