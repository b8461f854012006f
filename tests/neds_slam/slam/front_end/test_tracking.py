"""Tracking recovers a known perturbed pose on a rendered frame, and rejects divergent results."""

import math
from dataclasses import replace

import pytest
import torch

import wsplat
from neds_slam.configs import TrackingConfig
from neds_slam.common.poses import camera_distance_m, pose_from_quat_translation, rotation_angle_deg
from neds_slam.slam.front_end.tracking import track_frame

from tests.neds_slam.slam_scenes import intrinsics, room_map


def _rendered_frame(gmap, pose, K, width, height):
    g = gmap.render_tensors()
    out = wsplat.render(g.means, g.opacities, g.colors, pose, K, width, height, radii=g.radii)
    return out.color, out.depth


def _perturbed_start(device):
    """The test room, a frame rendered at a known pose, and a start 4 cm and ~3 degrees off it:
    (map, K, true camera_from_world, color, depth, start camera_from_world)."""
    gmap = room_map(device=device)
    K = intrinsics(device=device)
    true = pose_from_quat_translation(torch.tensor([1.0, 0.02, -0.015, 0.01], device=device),
                                      torch.tensor([0.05, -0.03, 0.1], device=device))
    color, depth = _rendered_frame(gmap, true, K, 64, 48)
    start = pose_from_quat_translation(torch.tensor([1.0, 0.0, 0.0, 0.0], device=device),
                                       torch.tensor([0.08, -0.01, 0.12], device=device))
    return gmap, K, true, color, depth, start


@pytest.mark.parametrize("depth_noise_weighting, camera_frame_steps", [(False, False), (True, False), (False, True)],
                         ids=["plain", "depth_noise_weighted", "camera_frame_steps"])
def test_recovers_perturbed_pose(device, depth_noise_weighting, camera_frame_steps):
    """From a start 4 cm and ~3 degrees off, tracking lands within 5 mm and 0.5 degree of the true pose (also
    with the depth residuals weighted by (median / z)^2: the weights carry the gradient through both depths)."""
    gmap, K, true, color, depth, start = _perturbed_start(device)
    assert float(camera_distance_m(start, true)) > 0.035 and float(rotation_angle_deg(start, true)) > 2.5
    config = TrackingConfig(iterations=80, lr_rotation=0.003, lr_translation=0.003,
                            depth_noise_weighting=depth_noise_weighting, camera_frame_steps=camera_frame_steps)
    result = track_frame(gmap.render_tensors(), color, depth, K, start, config)
    assert not result.diverged
    assert float(camera_distance_m(result.camera_from_world, true)) < 0.005
    assert float(rotation_angle_deg(result.camera_from_world, true)) < 0.5
    assert gmap.means.grad is None


def test_best_loss_pose_is_kept(device):
    """With a learning rate that makes Adam overshoot, the returned loss is the lowest seen, not the last."""
    gmap = room_map(device=device)
    K = intrinsics(device=device)
    true = torch.eye(4, device=device)
    color, depth = _rendered_frame(gmap, true, K, 64, 48)
    start = pose_from_quat_translation(torch.tensor([1.0, 0.0, 0.0, 0.0], device=device),
                                       torch.tensor([0.0, 0.0, 0.01], device=device))
    config = TrackingConfig(iterations=6, lr_rotation=0.05, lr_translation=0.05, log_every=1)
    result = track_frame(gmap.render_tensors(), color, depth, K, start, config)
    assert result.loss == min(result.loss_history)
    assert result.loss_history[-1] > 2 * result.loss


def test_divergence_falls_back_to_motion_model(device):
    """A pose that ends further than the divergence limit from the guess is replaced by the guess."""
    gmap = room_map(device=device)
    K = intrinsics(device=device)
    true = pose_from_quat_translation(torch.tensor([1.0, 0.0, 0.0, 0.0], device=device),
                                      torch.tensor([0.0, 0.0, 0.06], device=device))
    color, depth = _rendered_frame(gmap, true, K, 64, 48)
    start = torch.eye(4, device=device)
    config = TrackingConfig(iterations=40, lr_rotation=0.003, lr_translation=0.003, divergence_translation_m=0.01)
    result = track_frame(gmap.render_tensors(), color, depth, K, start, config)
    assert result.diverged and "jumped" in result.reason
    assert torch.equal(result.camera_from_world, start)


def test_non_finite_loss_is_divergence(device):
    """A frame with NaN colors gives a non-finite loss on every iteration and falls back to the guess."""
    gmap = room_map(device=device)
    K = intrinsics(device=device)
    color, depth = _rendered_frame(gmap, torch.eye(4, device=device), K, 64, 48)
    color = torch.full_like(color, math.nan)
    result = track_frame(gmap.render_tensors(), color, depth, K, torch.eye(4, device=device),
                         replace(TrackingConfig(), iterations=3))
    assert result.diverged and "non-finite" in result.reason


def test_decaying_learning_rate_changes_the_steps(device):
    """lr_final_fraction < 1 decays the step (the scheduler runs only then): from the same start the
    loss history departs from the constant-rate one after the first step, and both runs converge."""
    gmap = room_map(device=device)
    K = intrinsics(device=device)
    color, depth = _rendered_frame(gmap, torch.eye(4, device=device), K, 64, 48)
    start = pose_from_quat_translation(torch.tensor([1.0, 0.0, 0.0, 0.0], device=device),
                                       torch.tensor([0.0, 0.0, 0.01], device=device))
    histories = {}
    for fraction in (1.0, 0.01):
        config = TrackingConfig(iterations=20, lr_rotation=0.003, lr_translation=0.003, log_every=1,
                                lr_final_fraction=fraction)
        result = track_frame(gmap.render_tensors(), color, depth, K, start, config)
        assert not result.diverged and result.loss < result.loss_history[0]
        histories[fraction] = result.loss_history
    # The first two losses precede any decayed step (equal up to the order of CUDA's gradient atomics).
    assert histories[1.0][:2] == pytest.approx(histories[0.01][:2], rel=1e-4)
    assert histories[1.0][-1] != pytest.approx(histories[0.01][-1], rel=1e-3)


def test_normalised_loss_prefers_the_true_pose_where_the_sum_prefers_seeing_less():
    """A textured wall the map holds only part of, and a measured frame 0.2 brighter everywhere (an
    exposure change): Eq. 10's sum is lower 0.5 m to the side, where the map's edge enters the view and
    fewer pixels are masked; the mean (normalise_loss) is lowest at the true pose."""
    from neds_slam.slam.fused import fused_tracking_loss
    from neds_slam.slam.front_end.tracking import masked_pixels
    from tests.neds_slam.slam.map.view_pruning.walls import HEIGHT, K, WIDTH, wall_scene

    gmap = wall_scene([], half_extent_m=0.85).gmap
    gmap.colors[:] = (0.5 + 0.1 * gmap.means[:, :1]).expand(-1, 3)
    g = gmap.render_tensors()

    def losses(dx: float) -> tuple[float, float]:
        pose = torch.eye(4)
        pose[0, 3] = dx
        out = wsplat.render(g.means, g.opacities, g.colors, pose, K, WIDTH, HEIGHT, radii=g.radii)
        total = fused_tracking_loss(out.color, out.depth, out.alpha, color, depth, silhouette_threshold=0.99,
                                    color_weight=0.5, depth_weight=1.0, normalise_depth=True)
        return float(total), float(total / masked_pixels(out.alpha, depth, 0.99))

    reference = wsplat.render(g.means, g.opacities, g.colors, torch.eye(4), K, WIDTH, HEIGHT, radii=g.radii)
    color = (reference.color + 0.2).clamp(0, 1)
    depth = torch.full((HEIGHT, WIDTH), 2.0)  # the sensor sees more of the wall than the map holds
    (sum_true, mean_true), (sum_aside, mean_aside) = losses(0.0), losses(0.5)
    assert sum_aside < sum_true
    assert mean_true < mean_aside


def test_normalise_loss_divides_by_the_masked_pixels(device):
    """With normalise_loss the reported best loss is the summed one over the mask's pixel count."""
    gmap = room_map(device=device)
    K = intrinsics(device=device)
    pose = torch.eye(4, device=device)
    color, depth = _rendered_frame(gmap, pose, K, 64, 48)
    color = (color + 0.05).clamp(0, 1)
    base = TrackingConfig(iterations=1, lr_rotation=0.0, lr_translation=0.0)
    summed = track_frame(gmap.render_tensors(), color, depth, K, pose, base)
    mean = track_frame(gmap.render_tensors(), color, depth, K, pose, replace(base, normalise_loss=True))
    g = gmap.render_tensors()
    out = wsplat.render(g.means, g.opacities, g.colors, pose, K, 64, 48, radii=g.radii)
    count = int(((depth > 0) & (out.alpha > base.silhouette_threshold)).sum())
    assert count > 100
    assert mean.loss == pytest.approx(summed.loss / count, rel=1e-5)


def test_exposure_compensation_tracks_a_brighter_frame_to_the_same_pose(device):
    """The frame of test_recovers_perturbed_pose with its brightness changed (gain 0.8, offset +0.1, as
    auto-exposure does), colour only: with exposure_compensation tracking lands within 5 mm of the true
    pose (3.2 mm on the CPU; 5.3 mm from the original frame), less than half the error without it (9.4 mm)."""
    gmap = room_map(device=device)
    K = intrinsics(device=device)
    true = pose_from_quat_translation(torch.tensor([1.0, 0.02, -0.015, 0.01], device=device),
                                      torch.tensor([0.05, -0.03, 0.1], device=device))
    color, depth = _rendered_frame(gmap, true, K, 64, 48)
    shifted = (0.8 * color + 0.1).clamp(0, 1)
    start = pose_from_quat_translation(torch.tensor([1.0, 0.0, 0.0, 0.0], device=device),
                                       torch.tensor([0.08, -0.01, 0.12], device=device))
    config = TrackingConfig(iterations=80, lr_rotation=0.003, lr_translation=0.003, depth_weight=0.0)
    errors = {}
    for name, frame, compensate in (("shifted", shifted, False), ("compensated", shifted, True)):
        result = track_frame(gmap.render_tensors(), frame, depth, K, start, replace(config, exposure_compensation=compensate))
        errors[name] = float(camera_distance_m(result.camera_from_world, true))
    assert errors["compensated"] < 0.005
    assert errors["compensated"] < 0.5 * errors["shifted"]


def _stopped_camera(device):
    """A camera that stopped: the true pose is the previous one, while the constant-velocity guess runs on
    3 cm past it (beyond a 2 cm divergence limit, within the optimiser's reach)."""
    gmap = room_map(device=device)
    K = intrinsics(device=device)
    previous = pose_from_quat_translation(torch.tensor([1.0, 0.0, 0.0, 0.0], device=device),
                                          torch.tensor([0.0, 0.0, 0.1], device=device))
    color, depth = _rendered_frame(gmap, previous, K, 64, 48)
    guess = previous.clone()
    guess[2, 3] += 0.03
    config = TrackingConfig(iterations=60, lr_rotation=0.003, lr_translation=0.003, divergence_translation_m=0.02,
                            recovery_iterations=40)
    return gmap, K, previous, color, depth, guess, config


def test_divergence_is_recovered_from_the_previous_pose(device):
    """A frame whose first attempt runs beyond the limit from the guess is tracked again from the previous
    pose and lands on the true pose; without a recovery it falls back to the guess, 3 cm off."""
    gmap, K, previous, color, depth, guess, config = _stopped_camera(device)
    result = track_frame(gmap.render_tensors(), color, depth, K, guess, config, recovery_camera_from_world=previous)
    assert not result.diverged and "jumped" in result.recovered_from
    assert result.iterations == 100
    assert float(camera_distance_m(result.camera_from_world, previous)) < 0.003
    no_recovery = track_frame(gmap.render_tensors(), color, depth, K, guess, replace(config, recovery_iterations=0),
                              recovery_camera_from_world=previous)
    assert no_recovery.diverged and torch.equal(no_recovery.camera_from_world, guess)


def test_divergence_limits_scale_with_the_frame_stride(device):
    """The limits are per frame of the sequence: at stride 2 the same 3 cm jump from the guess is accepted."""
    gmap, K, previous, color, depth, guess, config = _stopped_camera(device)
    config = replace(config, recovery_iterations=0)
    assert track_frame(gmap.render_tensors(), color, depth, K, guess, config).diverged
    result = track_frame(gmap.render_tensors(), color, depth, K, guess, config, limit_scale=2.0)
    assert not result.diverged
    assert float(camera_distance_m(result.camera_from_world, previous)) < 0.003



def test_camera_frame_steps_do_not_depend_on_where_the_world_origin_is(device):
    """The same scene and perturbation with the world origin 3 m from the camera: world-frame steps
    (camera_from_world's own quaternion) turn the camera about that far origin, coupling rotation with
    translation, and 40 iterations end ~7 cm off; steps in the camera's frame converge as with the origin
    at the camera (< 1 cm)."""
    from neds_slam.slam.map.gaussian_map import GaussianMap

    K = intrinsics(device=device)
    room = room_map(device=device)
    shift = torch.tensor([3.0, 0.0, 0.0], device=device)
    gmap = GaussianMap.from_tensors(room.means + shift, room.radii, room.opacities, room.colors)
    world_from_shifted = torch.eye(4, device=device)
    world_from_shifted[:3, 3] = -shift
    true = pose_from_quat_translation(torch.tensor([1.0, 0.02, -0.015, 0.01], device=device),
                                      torch.tensor([0.05, -0.03, 0.1], device=device)) @ world_from_shifted
    color, depth = _rendered_frame(gmap, true, K, 64, 48)
    start = pose_from_quat_translation(torch.tensor([1.0, 0.0, 0.0, 0.0], device=device),
                                       torch.tensor([0.08, -0.01, 0.12], device=device)) @ world_from_shifted
    errors = {}
    for local in (False, True):
        config = TrackingConfig(iterations=40, lr_rotation=0.003, lr_translation=0.003, camera_frame_steps=local)
        result = track_frame(gmap.render_tensors(), color, depth, K, start, config)
        errors[local] = float(camera_distance_m(result.camera_from_world, true))
    assert errors[True] < 0.01 and errors[False] > 0.03


def test_converged_pose_stops_tracking_early_and_keeps_its_accuracy(device):
    """With converge_window set, tracking stops at the first window over which the pose barely moved: fewer
    iterations than asked, the pose as close to the truth as the full run's; a threshold of 0 never stops."""
    gmap, K, true, color, depth, start = _perturbed_start(device)
    base = TrackingConfig(iterations=200, lr_rotation=0.003, lr_translation=0.003)
    full = track_frame(gmap.render_tensors(), color, depth, K, start, base)
    early = track_frame(gmap.render_tensors(), color, depth, K, start,
                        replace(base, converge_window=10))
    never = track_frame(gmap.render_tensors(), color, depth, K, start,
                        replace(base, iterations=30, converge_window=10, converge_fraction=0.0))
    assert full.iterations == 200 and never.iterations == 30
    assert 10 <= early.iterations < 200 and early.iterations % 10 == 0
    for result in (full, early):
        assert float(camera_distance_m(result.camera_from_world, true)) < 0.005
        assert float(rotation_angle_deg(result.camera_from_world, true)) < 0.5
    assert float(camera_distance_m(early.camera_from_world, full.camera_from_world)) < 0.002


def test_coarse_level_alone_brings_the_pose_most_of_the_way(device):
    """40 iterations on the half-resolution frame and none at full resolution take the start (3.8 cm and
    3.1 degrees off) most of the way: a coarse render is blurrier and its depth on the walls seen at a
    slant is nearer than the block mean of the full-resolution depth, so it stops short of the truth,
    which the full-resolution iterations reach (next test)."""
    gmap, K, true, color, depth, start = _perturbed_start(device)
    config = TrackingConfig(iterations=0, coarse_iterations=40, lr_rotation=0.003, lr_translation=0.003)
    result = track_frame(gmap.render_tensors(), color, depth, K, start, config)
    assert not result.diverged and result.iterations == 40 and result.coarse_iterations == 40
    assert float(camera_distance_m(result.camera_from_world, true)) < 0.4 * float(camera_distance_m(start, true))
    assert float(rotation_angle_deg(result.camera_from_world, true)) < 0.4 * float(rotation_angle_deg(start, true))
    assert math.isfinite(result.loss)


def test_coarse_iterations_help_the_full_resolution_ones_and_both_are_counted(device):
    """30 coarse iterations before 20 at full resolution end nearer the truth than the 20 alone (rotation
    error 0.23 against 0.90 degrees here): the cheap level does the long way."""
    gmap, K, true, color, depth, start = _perturbed_start(device)
    fine = TrackingConfig(iterations=20, lr_rotation=0.003, lr_translation=0.003)
    alone = track_frame(gmap.render_tensors(), color, depth, K, start, fine)
    both = track_frame(gmap.render_tensors(), color, depth, K, start, replace(fine, coarse_iterations=30))
    assert both.iterations == 50 and both.coarse_iterations == 30 and alone.coarse_iterations == 0
    assert float(rotation_angle_deg(both.camera_from_world, true)) < 0.5 * float(rotation_angle_deg(alone.camera_from_world, true))
    assert float(camera_distance_m(both.camera_from_world, true)) <= float(camera_distance_m(alone.camera_from_world, true))


def test_the_recovery_runs_coarse_to_fine_too(device):
    """A diverged first attempt is tracked again coarse-to-fine: both attempts' coarse iterations count."""
    gmap, K, previous, color, depth, guess, config = _stopped_camera(device)
    config = replace(config, coarse_iterations=10)
    result = track_frame(gmap.render_tensors(), color, depth, K, guess, config, recovery_camera_from_world=previous)
    assert not result.diverged and result.recovered_from is not None
    assert result.coarse_iterations == 20
    assert result.iterations == 10 + config.iterations + 10 + config.recovery_iterations
    # Within 1 cm, not the 3 mm of the full-resolution recovery: it starts at the true pose, and the coarse
    # level's bias on this room (see test_coarse_level_alone_brings_the_pose_most_of_the_way) moves it off first.
    assert float(camera_distance_m(result.camera_from_world, previous)) < 0.01
