"""Geometric tracking (neds_slam.slam.front_end.icp): the vertex and normal maps and the point-to-plane rows against torch
references, ICP recovering a known motion, its refusal without overlap, and its use inside track_frame."""

import math

import pytest
import torch

import wsplat

from neds_slam.configs import IcpConfig, TrackingConfig
from neds_slam.slam.front_end.icp import depth_pyramid, icp_pose, rendered_depth, vertex_normal_maps
from neds_slam.common.poses import camera_distance_m, invert_rigid, pose_from_quat_translation, rotation_angle_deg
from neds_slam.slam.front_end.tracking import track_frame

from tests.neds_slam.slam_scenes import intrinsics, room_map


def _corner_depth(camera_from_world: torch.Tensor, K: torch.Tensor, width: int, height: int) -> torch.Tensor:
    """Depth [H, W] of three walls x = 1, y = 0.8 and z = 2.5 (world frame, metres) by ray casting: a
    scene that fixes all six degrees of freedom."""
    device = K.device
    v, u = torch.meshgrid(torch.arange(height, dtype=torch.float64, device=device),
                          torch.arange(width, dtype=torch.float64, device=device), indexing="ij")
    K64 = K.double()
    rays = torch.stack([(u - K64[0, 2]) / K64[0, 0], (v - K64[1, 2]) / K64[1, 1], torch.ones_like(u)], dim=-1)
    world_from_camera = invert_rigid(camera_from_world.double())
    origin = world_from_camera[:3, 3]
    directions = rays @ world_from_camera[:3, :3].T
    best = torch.full((height, width), float("inf"), dtype=torch.float64, device=device)
    for axis, position in ((0, 1.0), (1, 0.8), (2, 2.5)):
        t = (position - origin[axis]) / directions[..., axis]
        best = torch.where((t > 0) & (t < best), t, best)
    return torch.where(torch.isfinite(best), best, torch.zeros_like(best)).float()  # t is depth: rays have z = 1


def _reference_rows(source, reference, reference_from_current, config):
    """A torch reference of kernels.point_to_plane_rows at the finest level: [N, 8]."""
    fx, fy, cx, cy = reference.intrinsics
    R, t = reference_from_current[:3, :3].float(), reference_from_current[:3, 3].float()
    q = source.vertices @ R.T + t
    n_source = source.normals @ R.T
    has_normal = source.normals.abs().sum(dim=1) > 0
    z = q[:, 2]
    safe_z = torch.where(z > 0, z, torch.ones_like(z))
    u = torch.round(fx * q[:, 0] / safe_z + cx).long()
    v = torch.round(fy * q[:, 1] / safe_z + cy).long()
    inside = has_normal & (z > 0) & (u >= 0) & (u < reference.width) & (v >= 0) & (v < reference.height)
    target = (v.clamp(0, reference.height - 1) * reference.width + u.clamp(0, reference.width - 1))
    n = reference.normals[target]
    d = q - reference.vertices[target]
    cos_limit = math.cos(math.radians(config.max_normal_angle_deg))
    ok = (inside & (n.abs().sum(dim=1) > 0) & (torch.linalg.vector_norm(d, dim=1) <= config.max_distance_m)
          & ((n_source * n).sum(dim=1) >= cos_limit))
    r = (n * d).sum(dim=1)
    weight = torch.where(r.abs() > config.huber_m, config.huber_m / r.abs().clamp_min(1e-30), torch.ones_like(r))
    rows = torch.cat([torch.cross(q, n, dim=1), n, r[:, None], weight[:, None]], dim=1)
    return torch.where(ok[:, None], rows, torch.zeros_like(rows)), ok


def test_vertex_normal_maps_of_a_tilted_plane(device):
    """On a plane the vertices are the unprojected depths and every interior normal is the plane's unit
    normal, facing the camera; border pixels and invalid depth have none."""
    K = intrinsics(device=device)
    width, height = 64, 48
    v, u = torch.meshgrid(torch.arange(height, device=device, dtype=torch.float32),
                          torch.arange(width, device=device, dtype=torch.float32), indexing="ij")
    # The plane 0.2 x + 0.1 y + z = 2 (camera frame): z = 2 / (1 + 0.2 x' + 0.1 y'), x' = (u - cx) / fx.
    xn, yn = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    depth = 2.0 / (1.0 + 0.2 * xn + 0.1 * yn)
    depth[10, 20] = 0.0
    level = vertex_normal_maps(depth, K, edge_fraction=0.05)
    vertices = level.vertices.view(height, width, 3)
    assert torch.allclose(vertices[..., 2], depth, atol=1e-6)
    assert torch.allclose(vertices[..., 0], xn * depth, atol=1e-5)
    normals = level.normals.view(height, width, 3)
    expected = -torch.tensor([0.2, 0.1, 1.0], device=device) / math.sqrt(1.05)
    interior = normals[1:-1, 1:-1].reshape(-1, 3)
    known = interior.abs().sum(dim=1) > 0
    assert int((~known).sum()) == 5  # the invalid pixel and its four neighbours
    assert torch.allclose(interior[known], expected.expand_as(interior[known]), atol=1e-4)
    assert float(normals[0].abs().sum()) == 0 and float(normals[:, -1].abs().sum()) == 0
    assert float(normals[10, 20].abs().sum()) == 0 and float(vertices[10, 20].abs().sum()) == 0


def test_point_to_plane_rows_match_a_torch_reference(device):
    """Each pixel's row (J, r, Huber weight) and the rejections (distance, normal angle, outside, no normal)
    equal a torch reference's, at a relative pose that leaves some pixels unmatched."""
    from neds_slam.slam.front_end.icp import _rows

    K = intrinsics(device=device)
    width, height = 64, 48
    reference_pose = pose_from_quat_translation(torch.tensor([1.0, 0.05, -0.1, 0.02], device=device),
                                                torch.tensor([0.1, -0.05, 0.2], device=device))
    current_pose = pose_from_quat_translation(torch.tensor([1.0, 0.08, -0.06, 0.0], device=device),
                                              torch.tensor([0.16, -0.02, 0.25], device=device))
    config = IcpConfig(levels=1, max_distance_m=0.08, max_normal_angle_deg=20.0, huber_m=0.01)
    reference = vertex_normal_maps(_corner_depth(reference_pose, K, width, height), K, config.edge_fraction)
    source = vertex_normal_maps(_corner_depth(current_pose, K, width, height), K, config.edge_fraction)
    reference_from_current = reference_pose @ invert_rigid(current_pose)
    rows = _rows(source, reference, reference_from_current.double(), config, 1)
    expected, ok = _reference_rows(source, reference, reference_from_current, config)
    assert 0.2 < float(ok.float().mean()) < 0.95  # some matched, some rejected
    assert float(((rows[:, 7] > 0) != ok).float().sum()) <= 2  # rounding at a pixel boundary at most
    both = ok & (rows[:, 7] > 0)
    assert torch.allclose(rows[both], expected[both], atol=2e-5, rtol=1e-4)
    assert bool(((rows[:, 7] < 1) & both).any())  # Huber's weight is in play


def test_icp_recovers_a_known_motion(device):
    """From a start 4 cm and 3 degrees off the frame's true pose, ICP against the corner seen from the start
    lands within 1 mm and 0.05 degree, and is accepted."""
    K = intrinsics(device=device)
    width, height = 64, 48
    start = pose_from_quat_translation(torch.tensor([1.0, 0.02, -0.05, 0.01], device=device),
                                       torch.tensor([0.0, 0.0, 0.3], device=device))
    true = pose_from_quat_translation(torch.tensor([1.0, 0.035, -0.035, 0.025], device=device),
                                      torch.tensor([0.035, -0.025, 0.33], device=device))
    assert float(camera_distance_m(start, true)) > 0.03 and float(rotation_angle_deg(start, true)) > 2.0
    config = IcpConfig(levels=3, iterations=8)
    reference = depth_pyramid(_corner_depth(start, K, width, height), K, 3, config.edge_fraction)
    source = depth_pyramid(_corner_depth(true, K, width, height), K, 3, config.edge_fraction)
    result = icp_pose(source, reference, start, start, config)
    assert result.accepted and result.inlier_fraction > 0.8
    assert float(camera_distance_m(result.camera_from_world, true)) < 1e-3
    assert float(rotation_angle_deg(result.camera_from_world, true)) < 0.05


def test_icp_without_overlap_is_refused(device):
    """A reference that sees nothing (no map where the frame looks) matches no pixel: not accepted."""
    K = intrinsics(device=device)
    pose = torch.eye(4, device=device)
    depth = _corner_depth(pose, K, 64, 48)
    config = IcpConfig(levels=2)
    source = depth_pyramid(depth, K, 2, config.edge_fraction)
    reference = depth_pyramid(torch.zeros_like(depth), K, 2, config.edge_fraction)
    result = icp_pose(source, reference, pose, pose, config)
    assert not result.accepted and result.inlier_fraction == 0.0
    assert "matched" in result.reason
    assert torch.allclose(result.camera_from_world, pose, atol=1e-6)  # an empty system moves nothing


def test_rendered_depth_is_the_surface_where_the_silhouette_is_full(device):
    """The map's rendered depth over its silhouette lies on the room's walls where it is kept, and is 0 where
    the silhouette is under the threshold."""
    gmap = room_map(device=device)
    K = intrinsics(device=device)
    depth = rendered_depth(gmap.render_tensors(), torch.eye(4, device=device), K, 64, 48, alpha_threshold=0.95)
    assert depth.shape == (48, 64)
    kept = depth > 0
    assert float(kept.float().mean()) > 0.5
    assert float(depth[kept].min()) > 0.5


def test_track_frame_starts_from_icp(device):
    """With ICP on and no photometric iteration, track_frame returns ICP's pose, accepted, near the truth:
    the geometric start is what the photometric refinement then begins from."""
    gmap = room_map(device=device)
    K = intrinsics(device=device)
    true = pose_from_quat_translation(torch.tensor([1.0, 0.02, -0.015, 0.01], device=device),
                                      torch.tensor([0.05, -0.03, 0.1], device=device))
    g = gmap.render_tensors()
    depth = rendered_depth(g, true, K, 64, 48, alpha_threshold=0.0)
    color = torch.full((48, 64, 3), 0.5, device=device)
    start = pose_from_quat_translation(torch.tensor([1.0, 0.0, 0.0, 0.0], device=device),
                                       torch.tensor([0.08, -0.01, 0.12], device=device))
    config = TrackingConfig(iterations=0, icp=IcpConfig(levels=3, iterations=8))
    result = track_frame(g, color, depth, K, start, config)
    assert result.icp_accepted and not result.diverged
    assert result.icp_inlier_fraction > 0.5
    start_error = float(camera_distance_m(start, true))
    assert float(camera_distance_m(result.camera_from_world, true)) < 0.05 * start_error
    off = replace_icp(config, levels=0)
    plain = track_frame(g, color, depth, K, start, off)
    assert plain.icp_accepted is None and torch.equal(plain.camera_from_world, start)


def test_an_icp_pose_the_image_disagrees_with_is_not_the_start(device, monkeypatch):
    """An accepted ICP pose whose photometric loss is worse than the motion model's (ICP slid along a
    surface) does not start the refinement: icp_accepted is False and, with no photometric iteration,
    the start pose stands; the same pose given as the truth is taken."""
    from dataclasses import replace

    import neds_slam.slam.front_end.tracking as tracking
    from neds_slam.slam.front_end.icp import IcpResult

    gmap = room_map(device=device)
    K = intrinsics(device=device)
    g = gmap.render_tensors()
    true = pose_from_quat_translation(torch.tensor([1.0, 0.01, -0.01, 0.0], device=device),
                                      torch.tensor([0.02, -0.01, 0.05], device=device))
    with torch.no_grad():
        out = wsplat.render(g.means, g.opacities, g.colors, true, K, 64, 48, radii=g.radii)
    color, depth = out.color, rendered_depth(g, true, K, 64, 48, alpha_threshold=0.0)
    slid = true.clone()
    slid[0, 3] += 0.3  # 30 cm sideways: far worse in the image than the start, 1 cm off
    start = true.clone()
    start[1, 3] += 0.01
    config = TrackingConfig(iterations=0, icp=IcpConfig(levels=1, iterations=1))
    for found, taken in ((slid, False), (true, True)):
        monkeypatch.setattr(tracking, "icp_pose", lambda *args, pose=found: IcpResult(pose, 0.9, 0.001, True))
        result = track_frame(g, color, depth, K, start, config)
        assert result.icp_accepted is taken
        assert torch.equal(result.camera_from_world, found if taken else start)
    # Coarse-to-fine iterations start from ICP's pose too (steps of size 0: the pose stays where it started).
    still = replace(config, coarse_iterations=2, lr_rotation=0.0, lr_translation=0.0)
    result = track_frame(g, color, depth, K, start, still)
    assert result.icp_accepted and result.coarse_iterations == 2
    assert float(camera_distance_m(result.camera_from_world, true)) < 1e-5


def replace_icp(config: TrackingConfig, **changes) -> TrackingConfig:
    """config with its icp settings changed."""
    from dataclasses import replace

    return replace(config, icp=replace(config.icp, **changes))


@pytest.mark.parametrize("levels", [1, 3])
def test_pyramid_levels_halve(device, levels):
    """depth_pyramid gives `levels` levels, finest first, each half the size of the one before."""
    K = intrinsics(device=device)
    depth = _corner_depth(torch.eye(4, device=device), K, 64, 48)
    pyramid = depth_pyramid(depth, K, levels, 0.05)
    assert [(level.width, level.height) for level in pyramid] == [(64 >> k, 48 >> k) for k in range(levels)]
    assert all(level.vertices.shape == (level.width * level.height, 3) for level in pyramid)
