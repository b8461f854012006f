"""wsplat.render's forward pass against the dense pure-torch reference."""

import pytest
import torch

import wsplat
from wsplat.buffers import FORWARD_ONLY
from tests.wsplat.dense_reference import render_dense
from tests.wsplat.scenes import make_scene

OUTPUTS = ("color", "depth", "alpha", "features", "visibility")


@pytest.mark.parametrize("isotropic", [True, False], ids=["iso", "aniso"])
@pytest.mark.parametrize("cameras", [1, 3])
@pytest.mark.parametrize("feature_dim", [0, 1, 3, 16])
@pytest.mark.parametrize("background", [False, True], ids=["black", "bg"])
def test_forward_matches_dense_reference(device, isotropic, cameras, feature_dim, background):
    """Every output equals the dense reference to 1e-4 (isotropic/anisotropic, 1/3 cameras, D, background)."""
    scene = make_scene(isotropic=isotropic, cameras=cameras, feature_dim=feature_dim, background=background)
    ref = render_dense(*scene.args(), **scene.kwargs)
    out = wsplat.render(*scene.to(device).args(), **scene.to(device).kwargs)
    batch = (cameras,) if cameras > 1 else ()
    assert out.color.shape == (*batch, scene.height, scene.width, 3)
    assert out.visibility.shape == (*batch, scene.means.shape[0])
    for name in OUTPUTS:
        got, want = getattr(out, name), getattr(ref, name)
        if want is None:
            assert got is None
            continue
        assert got.device.type == torch.device(device).type
        assert (got.cpu() - want).abs().max() < 1e-4, name
    assert torch.equal(out.radii_px.cpu(), ref.radii_px)
    assert float(ref.alpha.max()) > 0.5, "scene should actually cover the image"


def test_radii_px_zero_exactly_for_culled(device):
    """radii_px is 0 for Gaussians behind the camera and positive for visible ones."""
    scene = make_scene(n=20)
    scene.means[:5, 2] = -1.0
    out = wsplat.render(*scene.to(device).args(), **scene.to(device).kwargs)
    assert torch.all(out.radii_px[:5] == 0)
    assert torch.all(out.visibility[:5] == 0)
    assert int((out.radii_px[5:] > 0).sum()) >= 10


def test_binning_covers_exactly_the_touched_tiles(device):
    """The number of tile-Gaussian intersections equals a brute-force count of tiles each ellipse touches."""
    from wsplat.rasterize import Rasterization, Scene
    from tests.wsplat.dense_reference import count_touched_tiles

    scene = make_scene(n=80, width=70, height=50, isotropic=False)
    dev = torch.device(device)
    s = scene.to(dev)
    K = s.K
    raster = Rasterization(Scene(
        s.means, None, s.kwargs["scales"], s.kwargs["quats"], s.opacities, s.colors, s.camera_from_world[None],
        torch.stack([K[0, 0], K[1, 1], K[0, 2], K[1, 2]])[None], torch.zeros(3, device=dev),
        s.width, s.height, 0.01, 1e4))
    raster.forward()
    expected = count_touched_tiles(*scene.args(), **scene.kwargs)
    assert expected > 80
    assert raster.num_intersections == expected


def test_depth_is_unnormalised_weighted_sum(device):
    """A single opaque-ish Gaussian: depth equals alpha times its camera z at every pixel."""
    scene = make_scene(n=1)
    scene.means[0] = torch.tensor([0.0, 0.0, 3.0])
    out = wsplat.render(*scene.to(device).args(), **scene.to(device).kwargs)
    assert float(out.alpha.max()) > 0.1
    assert torch.allclose(out.depth, 3.0 * out.alpha, atol=1e-5)


def test_composite_variants_agree(device, wsplat_settings):
    """The simple and the shared-memory, warp-reduced compositing give the same images and the same
    gradients of every input."""
    from wsplat.variants import COMPOSITE_VARIANTS

    scene = make_scene(n=150, width=50, height=40, feature_dim=3, cameras=2).to(device)
    variants = COMPOSITE_VARIANTS
    results = {}
    for variant in variants:
        wsplat_settings(composite=variant)
        leaves = dict(means=scene.means.clone(), opacities=scene.opacities.clone(), colors=scene.colors.clone(),
                      features=scene.kwargs["features"].clone())
        for t in leaves.values():
            t.requires_grad_(True)
        kwargs = {**scene.kwargs, "features": leaves["features"]}
        out = wsplat.render(leaves["means"], leaves["opacities"], leaves["colors"], *scene.args()[3:], **kwargs)
        (out.color.square().sum() + out.depth.sum() + out.features.sum() + out.alpha.sum()).backward()
        results[variant] = ((out.color, out.depth, out.features, out.visibility),
                            {name: t.grad for name, t in leaves.items()})
    images_ref, grads_ref = results["simple"]
    for variant in variants[1:]:
        images, grads = results[variant]
        for a, b in zip(images_ref, images):
            assert torch.allclose(a, b, atol=1e-6, rtol=1e-5), variant
        # Gradients are sums of atomics whose order differs between variants (and runs) on CUDA.
        for name, ref in grads_ref.items():
            assert float(ref.norm()) > 0, name
            assert float((grads[name] - ref).norm() / ref.norm()) < 1e-5, (variant, name)

@pytest.mark.parametrize("num_values", [1, 2, 3, 7, 10, 13, 23, 32, 33, 42, 64, 71])
def test_transposed_warp_sum_plan_adds_every_value_once(num_values):
    """A lane-by-lane simulation of the transposed butterfly (warp_reduce.transposed_sum_snippet's plan):
    every column receives exactly the sum of that value over the 32 lanes, from exactly one lane."""
    from wsplat.kernels.warp_reduce import transposed_sum_column, transposed_sum_plan

    halvings, pair_sums, held = transposed_sum_plan(num_values)
    gen = torch.Generator().manual_seed(num_values)
    values = torch.randn(32, num_values, dtype=torch.float64, generator=gen)
    sums = [list(values[lane]) for lane in range(32)]
    for offset, kept, count in halvings:
        padded = [s + [0.0] * (2 * kept - count) for s in sums]
        sums = [[padded[lane][i + (kept if lane & offset else 0)] + padded[lane ^ offset][i + (kept if lane & offset else 0)]
                 for i in range(kept)] for lane in range(32)]
    for offset in pair_sums:
        sums = [[sums[lane][0] + sums[lane ^ offset][0]] for lane in range(32)]
    added = torch.zeros(num_values, dtype=torch.float64)
    times = torch.zeros(num_values, dtype=torch.int64)
    for lane in range(32):
        if any(lane & offset for offset in pair_sums):
            continue  # the partner with the bit clear adds the pair's common total
        for slot in range(held):
            column = transposed_sum_column(lane, slot, halvings)
            if column is not None:
                added[column] += sums[lane][slot]
                times[column] += 1
    assert times.tolist() == [1] * num_values
    assert torch.allclose(added, values.sum(0))
    # The point of the transposition: far fewer shuffles than five per value.
    shuffles = sum(kept for _, kept, _ in halvings) + len(pair_sums)
    assert shuffles <= num_values + 5


def test_cpu_threads_split_tiles_without_changing_the_render(monkeypatch, wsplat_settings):
    """CPU compositing dealt out to several threads (each with its own visibility and gradient buffers)
    gives the single-threaded images, visibility and gradients."""
    import wsplat.rasterize as rasterize
    import wsplat.variants as variants

    wsplat_settings(composite="simple")
    monkeypatch.setattr(variants, "MIN_INTERSECTIONS_PER_THREAD", 1)  # split even this small render
    parts_used = []
    run_in_parts = rasterize.run_in_parts
    monkeypatch.setattr(rasterize, "run_in_parts",
                        lambda k, device, parts, launch: (parts_used.append(parts), run_in_parts(k, device, parts, launch)))
    scene = make_scene(n=120, width=50, height=40, feature_dim=2, cameras=2)
    results = {}
    for threads in (1, 3, 3):  # the second 3-thread render runs on the pool (a kernel's first launch does not)
        wsplat_settings(cpu_threads=threads)
        means = scene.means.clone().requires_grad_(True)
        colors = scene.colors.clone().requires_grad_(True)
        out = wsplat.render(means, scene.opacities, colors, *scene.args()[3:], **scene.kwargs)
        (out.color.square().sum() + out.depth.sum() + out.features.sum()).backward()
        results[threads] = (out.color, out.depth, out.alpha, out.features, out.visibility, means.grad, colors.grad)
    assert max(parts_used) == 3
    for a, b in zip(results[1][:5], results[3][:5]):
        assert torch.equal(a, b)  # each pixel is composited by one thread, in the same order
    assert float(results[3][4].max()) > 0
    for a, b in zip(results[1][5:], results[3][5:]):  # gradient sums in another order
        assert float((a - b).norm() / a.norm()) < 1e-5


def _c_to_python(text: str) -> str:
    """The few C forms transposed_sum_snippet emits, as Python expressions."""
    import re

    text = text.replace("0xffffffffu", "0")
    text = re.sub(r"\b(\d+)u\b", r"\1", text)
    text = re.sub(r"\b(\d+\.\d+)f\b", r"\1", text)
    text = re.sub(r"__shfl_xor_sync\(0, (\w+), (\d+)\)", r"_shfl('\1', \2)", text)
    text = re.sub(r"(\(lane & \d+\)|\w+) \? (\w+) : (\w+)", r"(\2 if \1 else \3)", text)
    return text.replace("&&", "and").replace("true", "True")


def _run_snippet_on_32_lanes(snippet: str, values: torch.Tensor) -> list[tuple[int, float]]:
    """Interprets the CUDA branch of a transposed_sum_snippet on 32 lanes in lockstep (each statement's
    right-hand side is evaluated on every lane before any lane assigns). Returns the (column, value)
    atomic adds of all lanes."""
    import re

    cuda = snippet.split("#if defined(__CUDA_ARCH__)")[1].split("#else")[0]
    env = [{"lane": lane, "values": values[lane].tolist()} for lane in range(32)]
    adds, owner = [], "True"
    for line in cuda.splitlines():
        line = line.strip()
        if line.startswith("if (") and line.endswith("{"):
            owner = _c_to_python(line[4:-3])
            continue
        for statement in line.split(";"):
            statement = re.sub(r"\b(const|float|bool|int|unsigned)\s+", "", statement.strip(" {}"))
            if not statement or statement.startswith("lane ="):
                continue
            atomic = re.fullmatch(r"if \(real\) atomicAdd\(wp::address\(out, row, col\), (\w+)\)", statement)
            if atomic:
                adds += [(e["col"], e[atomic.group(1)]) for e in env
                         if e["real"] and eval(owner, {}, {"lane": e["lane"]})]  # noqa: S307
                continue
            name, op, rhs = re.fullmatch(r"(\w+) (\+?=) (.*)", statement).groups()
            rhs = _c_to_python(rhs)
            new = [eval(rhs, {}, {**e, "_shfl": lambda v, o, lane=e["lane"]: env[lane ^ o][v]}) for e in env]  # noqa: S307
            for e, value in zip(env, new):
                e[name] = e[name] + value if op == "+=" else value
    return adds


@pytest.mark.parametrize("num_values", [1, 6, 10, 13, 32, 42])
def test_transposed_warp_sum_snippet_text_adds_every_column_once(num_values):
    """The emitted CUDA text itself, interpreted on 32 lanes: each column gets its 32-lane sum once."""
    from wsplat.kernels.warp_reduce import transposed_sum_snippet

    snippet = transposed_sum_snippet([f"values[{i}]" for i in range(num_values)], "out", "row")
    values = torch.randn(32, num_values, dtype=torch.float64, generator=torch.Generator().manual_seed(7))
    adds = _run_snippet_on_32_lanes(snippet, values)
    assert sorted(col for col, _ in adds) == list(range(num_values))
    totals = dict(adds)
    assert torch.allclose(torch.tensor([totals[c] for c in range(num_values)], dtype=torch.float64), values.sum(0))



@pytest.mark.parametrize("variant", ["simple", "culled"])
def test_forward_only_buffers_are_freed_before_the_backward(device, wsplat_settings, variant):
    """While a backward is pending, the render holds what the backward reads and none of its forward-only
    buffers (depth sort, scan scratch, tile keys, per-Gaussian records): neither through an attribute nor
    through a cached kernel view (buffers are carved out of shared allocations, and a slice of one would
    keep all of it). White-box: it reads the arena's bookkeeping."""
    import gc

    from wsplat.rasterize import Rasterization, Scene

    wsplat_settings(composite=variant)
    scene = make_scene(n=60, width=48, height=32, isotropic=True).to(torch.device(device))
    K = scene.K
    raster = Rasterization(Scene(
        scene.means, scene.kwargs["radii"], None, None, scene.opacities, scene.colors, scene.camera_from_world[None],
        torch.stack([K[0, 0], K[1, 1], K[0, 2], K[1, 2]])[None], torch.zeros(3, device=scene.means.device),
        scene.width, scene.height, 0.01, 1e4))
    raster.forward()
    gc.collect()
    arena = raster.arena
    assert raster.num_intersections > 60
    assert len(arena._forward_only) == 4  # per-Gaussian records, depth sort, scan, tile keys
    assert arena.forward_only_alive() == 0
    held = {storage for _, _, storage in arena._views.values()}
    assert raster.sorted_ids.untyped_storage().data_ptr() in held  # the backward reads the sorted ids
    assert not held & arena._forward_only_storages
    with pytest.raises(RuntimeError, match="after the forward ended"):
        arena.empty(FORWARD_ONLY, 4)


@pytest.mark.parametrize("mode", ["no_grad", "no_input_requires_grad"])
def test_a_render_without_gradients_skips_autograd_and_gives_the_same_images(device, monkeypatch, mode):
    """Under torch.no_grad, or with no input requiring grad, render takes the forward-only path (no
    autograd node: RenderFunction is never applied and a backward is refused) and its outputs
    equal, bit for bit, those of a differentiable render of the same scene."""
    import importlib

    from wsplat.rasterize import Rasterization

    render_module = importlib.import_module("wsplat.render")  # the module, not the function wsplat exports

    scene = make_scene(n=40, feature_dim=3).to(torch.device(device))
    args, kwargs = scene.args(), scene.kwargs
    differentiable = [t.clone().requires_grad_(True) if i == 0 else t for i, t in enumerate(args)]
    reference = wsplat.render(*differentiable, **kwargs)
    assert reference.color.requires_grad

    made = []
    original_init = Rasterization.__init__

    def recording_init(self, *a, **k):
        original_init(self, *a, **k)
        made.append(self)

    def refuse(*_):
        raise AssertionError("RenderFunction.apply called for a render without gradients")

    monkeypatch.setattr(Rasterization, "__init__", recording_init)
    monkeypatch.setattr(render_module.RenderFunction, "apply", refuse)
    if mode == "no_grad":
        with torch.no_grad():
            out = wsplat.render(*differentiable, **kwargs)
    else:
        out = wsplat.render(*args, **kwargs)
    assert not out.color.requires_grad and out.color.grad_fn is None
    assert len(made) == 1 and not made[0].for_backward
    with pytest.raises(RuntimeError, match="without a backward"):
        made[0].backward(torch.zeros_like(made[0].images.channels), torch.zeros_like(made[0].images.depth),
                         torch.zeros_like(made[0].images.alpha))
    for name in OUTPUTS + ("radii_px",):
        assert torch.equal(getattr(out, name), getattr(reference, name).detach()), name


@pytest.mark.parametrize("variant", ["simple", "culled"])
def test_the_packed_and_the_public_launch_paths_render_the_same(device, wsplat_settings, variant):
    """A render and its gradients are the same whichever way launches are filled (wsplat.configure(launch=)):
    bit for bit on the CPU; on CUDA to the gradient atomics' order."""
    from wsplat import launcher, settings

    if launcher._internals.packed_path_problems():
        pytest.skip("the packed path is not available on this Warp (test_warp_internals.py says why)")
    wsplat_settings(composite=variant)
    scene = make_scene(n=70, feature_dim=3, cameras=2, isotropic=False).to(torch.device(device))
    results = {}
    for path in launcher.PATHS:
        with settings.overridden(launch=path):
            leaves = [scene.means.clone().requires_grad_(True), scene.opacities.clone().requires_grad_(True)]
            out = wsplat.render(leaves[0], leaves[1], *scene.args()[2:], **scene.kwargs)
            (out.color.square().sum() + out.depth.sum() + out.features.sum() + out.alpha.sum()).backward()
            results[path] = ([getattr(out, name) for name in OUTPUTS + ("radii_px",)], [t.grad for t in leaves])
    (images_a, grads_a), (images_b, grads_b) = results.values()
    assert float(images_a[2].detach().max()) > 0.5  # the scene covers the image
    for a, b in zip(images_a, images_b):
        assert torch.equal(a, b)
    for a, b in zip(grads_a, grads_b):
        if device.type == "cpu":
            assert torch.equal(a, b)
        else:
            torch.testing.assert_close(a, b, rtol=0, atol=1e-4 * float(a.abs().max()))
