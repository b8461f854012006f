"""Two threads rendering different scenes at once (a tracking and a mapping thread) get what each render
gives alone: the launcher's commands, the caches and the CPU tile kernels are safe for concurrent callers."""

from __future__ import annotations

import contextlib
import threading

import pytest
import torch

import wsplat
from tests.wsplat.scenes import make_scene
from wsplat.variants import COMPOSITE_VARIANTS

ROUNDS = 4


def _render_and_grad(scene):
    """Images, visibility and the gradients of means, colours and features for a fixed loss."""
    means = scene.means.clone().requires_grad_(True)
    colors = scene.colors.clone().requires_grad_(True)
    features = scene.kwargs["features"].clone().requires_grad_(True)
    out = wsplat.render(means, scene.opacities, colors, scene.camera_from_world, scene.K, scene.width, scene.height,
                        radii=scene.kwargs["radii"], features=features)
    (out.color.square().sum() + out.depth.sum() + out.features.sum() + out.alpha.sum()).backward()
    return [out.color.detach(), out.depth.detach(), out.alpha.detach(), out.features.detach(), out.visibility,
            means.grad, colors.grad, features.grad]


def _in_threads(work, count: int) -> list:
    results: list = [None] * count
    errors: list = []
    barrier = threading.Barrier(count)

    def run(index: int) -> None:
        try:
            stream = torch.cuda.Stream() if torch.cuda.is_available() else None
            barrier.wait()
            with torch.cuda.stream(stream) if stream is not None else contextlib.nullcontext():
                results[index] = work(index)
            if stream is not None:
                stream.synchronize()
        except BaseException as error:  # re-raised in the test's thread
            errors.append(error)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=600)
    if errors:
        raise errors[0]
    return results


def assert_equal_up_to_atomic_order(want: torch.Tensor, got: torch.Tensor) -> None:
    """CUDA's gradient atomics add a Gaussian's per-pixel terms in any order, so a gradient is the same only
    up to the last bits of a float32 sum of many terms: on an H100 (2026-12-22), with the two-thread test
    below, a gradient of -6.2309 came back as -6.2308, 1.6e-5 relative, failing the rtol 1e-5 this test had
    (at efc50ec as well; every other CUDA concurrency test passed after the stream fix). The bound is
    1e-4 of the tensor's largest magnitude; what a race does (a lost update, a pixel composited with
    another thread's buffers) moves values by the order of the values."""
    assert want.shape == got.shape and want.dtype == got.dtype
    if want.dtype in (torch.bool, torch.int32, torch.int64):
        assert torch.equal(want, got)
        return
    scale = float(want.abs().max()) if want.numel() else 0.0
    assert torch.allclose(want, got, rtol=1e-4, atol=1e-4 * max(scale, 1e-6)), float((want - got).abs().max())


@pytest.mark.parametrize("variant", COMPOSITE_VARIANTS)
def test_cuda_renders_alone_differ_only_by_atomic_order(device, wsplat_settings, variant):
    """The tolerance above holds between two renders of one scene in one thread, one after the other: what
    it allows is the atomics' order, not something the threads bring (a check of the bound, which the
    two-thread tests rely on)."""
    _cuda_only(device)
    wsplat_settings(composite=variant)
    scene = make_scene(n=220, width=64, height=48, feature_dim=3, cameras=2, seed=0).to(device)
    first, second = _render_and_grad(scene), _render_and_grad(scene)
    for want, got in zip(first, second):
        assert_equal_up_to_atomic_order(want, got)


@pytest.mark.parametrize("variant", COMPOSITE_VARIANTS)
def test_two_threads_rendering_at_once_get_each_render_alone(device, wsplat_settings, variant):
    wsplat_settings(composite=variant, cpu_threads=2)  # on the CPU each render also splits over the pool
    scenes = [make_scene(n=220, width=64, height=48, feature_dim=3, cameras=2, seed=seed).to(device)
              for seed in (0, 1)]
    alone = [_render_and_grad(scene) for scene in scenes]
    together = _in_threads(lambda i: [_render_and_grad(scenes[i]) for _ in range(ROUNDS)], 2)
    for index, rounds in enumerate(together):
        for result in rounds:
            for want, got in zip(alone[index], result):
                if device.type == "cpu":
                    assert torch.equal(want, got)  # each pixel by one thread, each sum in a fixed order
                else:
                    assert_equal_up_to_atomic_order(want, got)
    assert float(alone[0][0].sub(alone[1][0]).abs().max()) > 0.01  # the two scenes do differ


def test_two_threads_tracking_and_visibility_at_once(device):
    """A visibility pass (VCVP's) in one thread while another renders: each as alone."""
    scenes = [make_scene(n=220, width=64, height=48, feature_dim=3, cameras=2, seed=seed).to(device)
              for seed in (2, 3)]
    seen_alone = wsplat.visibility(scenes[1].means, scenes[1].opacities, scenes[1].camera_from_world, scenes[1].K,
                                   scenes[1].width, scenes[1].height, radii=scenes[1].kwargs["radii"]).visibility
    render_alone = _render_and_grad(scenes[0])

    def work(index: int):
        if index == 0:
            return [_render_and_grad(scenes[0]) for _ in range(ROUNDS)]
        s = scenes[1]
        return [wsplat.visibility(s.means, s.opacities, s.camera_from_world, s.K, s.width, s.height,
                                  radii=s.kwargs["radii"]).visibility for _ in range(ROUNDS)]

    renders, visibilities = _in_threads(work, 2)
    for seen in visibilities:
        assert torch.equal(seen, seen_alone)
    for result in renders:
        for want, got in zip(render_alone, result):
            if device.type == "cpu":
                assert torch.allclose(want, got, rtol=1e-5, atol=1e-6)
            else:
                assert_equal_up_to_atomic_order(want, got)


def _cuda_only(device) -> None:
    if device.type != "cuda":
        pytest.skip("Warp's device-wide current stream exists on CUDA only")


def test_warp_device_stream_is_set_only_under_the_lock(device, monkeypatch):
    """A render, its backward, the fused losses and the Adam step set Warp's device-wide current stream only
    while holding launcher.device_stream_lock (another thread's work would run on it otherwise)."""
    _cuda_only(device)
    from neds_slam.slam import fused
    from neds_slam.slam.map.adam import adam_rows_step
    from wsplat import launcher

    wp_device = launcher.warp_device(device)
    owned: list[bool] = []
    original = type(wp_device).set_stream

    def spy(self, stream, sync=True):
        owned.append(launcher.device_stream_lock._is_owned())
        return original(self, stream, sync)

    monkeypatch.setattr(type(wp_device), "set_stream", spy)
    scene = make_scene(n=220, width=64, height=48, feature_dim=3, cameras=1, seed=4).to(device)
    _render_and_grad(scene)
    image = torch.rand(48, 64, 3, device=device, requires_grad=True)
    depth = torch.rand(48, 64, device=device, requires_grad=True)
    fused.fused_mapping_loss(image, depth, image.detach(), depth.detach(), color_weight=0.5, depth_weight=1.0,
                             l1_weight=0.2).backward()
    param = torch.rand(10, 3, device=device)
    adam_rows_step(param, torch.zeros_like(param), torch.zeros_like(param), torch.zeros(10, device=device),
                   torch.rand_like(param), lr=0.1, betas=(0.9, 0.999), eps=1e-8)
    torch.cuda.synchronize(device)
    assert owned, "the render's sorts set the device stream"
    assert all(owned), f"{owned.count(False)} of {len(owned)} stream changes were made without the lock"


def test_each_sort_runs_on_its_threads_stream(device, monkeypatch):
    """Two threads rendering at once on their own streams: every radix sort is issued on the stream of the
    thread that asked for it, never on the other thread's (which does not wait for its inputs)."""
    _cuda_only(device)
    import warp as wp

    from wsplat import launcher

    wp_device = launcher.warp_device(device)
    mismatches: list[tuple[int, int]] = []
    sorts: list[int] = []
    original = wp.utils.radix_sort_pairs

    def spy(*args, **kwargs):
        wanted = torch.cuda.current_stream(device).cuda_stream
        used = wp_device.stream.cuda_stream
        sorts.append(used)
        if used != wanted:
            mismatches.append((wanted, used))
        return original(*args, **kwargs)

    monkeypatch.setattr(wp.utils, "radix_sort_pairs", spy)
    scenes = [make_scene(n=220, width=64, height=48, feature_dim=3, cameras=2, seed=seed).to(device)
              for seed in (5, 6)]
    _in_threads(lambda i: [_render_and_grad(scenes[i]) for _ in range(5 * ROUNDS)], 2)
    assert len(sorts) >= 2 * 2 * 5 * ROUNDS  # two sorts a render
    assert len(set(sorts)) == 2  # the two threads' streams
    assert not mismatches, f"{len(mismatches)} of {len(sorts)} sorts ran on another thread's stream"
