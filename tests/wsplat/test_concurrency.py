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
                else:  # CUDA's gradient atomics add in any order
                    assert torch.allclose(want, got, rtol=1e-5, atol=1e-6)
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
            assert torch.allclose(want, got, rtol=1e-5, atol=1e-6)
