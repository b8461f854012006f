"""wsplat.render's gradients: against autograd through the dense reference, and against finite differences."""

import pytest
import torch

import wsplat
from wsplat.variants import COMPOSITE_VARIANTS
from tests.wsplat.dense_reference import render_dense
from tests.wsplat.scenes import make_scene

PARAMETERS = ("means", "opacities", "colors", "camera_from_world", "radii", "scales", "quats", "features")


def _loss_and_grads(render_fn, scene, cotangents, dtype=None):
    """sum(cotangent * output) over every differentiable output, and the gradient of every parameter."""
    leaves = {"means": scene.means, "opacities": scene.opacities, "colors": scene.colors,
              "camera_from_world": scene.camera_from_world, **{k: v for k, v in scene.kwargs.items() if k != "background"}}
    leaves = {k: v.detach().clone().requires_grad_(True) for k, v in leaves.items()}
    kwargs = {k: leaves[k] for k in scene.kwargs if k in leaves}
    if "background" in scene.kwargs:
        kwargs["background"] = scene.kwargs["background"]
    out = render_fn(leaves["means"], leaves["opacities"], leaves["colors"], leaves["camera_from_world"], scene.K,
                    scene.width, scene.height, **kwargs)
    loss = (out.color * cotangents["color"]).sum() + (out.depth * cotangents["depth"]).sum() \
        + (out.alpha * cotangents["alpha"]).sum()
    if out.features is not None:
        loss = loss + (out.features * cotangents["features"]).sum()
    loss.backward()
    return loss, {k: v.grad for k, v in leaves.items()}


def _cotangents(scene, feature_dim, cameras, seed=1):
    gen = torch.Generator().manual_seed(seed)
    shape = ((cameras,) if cameras > 1 else ()) + (scene.height, scene.width)
    return {"color": torch.randn(*shape, 3, generator=gen), "depth": torch.randn(*shape, generator=gen),
            "alpha": torch.randn(*shape, generator=gen), "features": torch.randn(*shape, max(feature_dim, 1), generator=gen)}


@pytest.mark.parametrize("isotropic", [True, False], ids=["iso", "aniso"])
@pytest.mark.parametrize("cameras", [1, 3])
@pytest.mark.parametrize("feature_dim", [0, 3, 16])
@pytest.mark.parametrize("background", [False, True], ids=["black", "bg"])
def test_gradients_match_dense_autograd(device, isotropic, cameras, feature_dim, background):
    """Every parameter's gradient equals autograd through the dense reference (relative error < 1e-3)."""
    scene = make_scene(isotropic=isotropic, cameras=cameras, feature_dim=feature_dim, background=background)
    cot = _cotangents(scene, feature_dim, cameras)
    _, want = _loss_and_grads(render_dense, scene, cot)
    dev_cot = {k: v.to(device) for k, v in cot.items()}
    _, got = _loss_and_grads(wsplat.render, scene.to(device), dev_cot)
    assert set(got) == set(want)
    for name, ref in want.items():
        assert got[name] is not None, name
        assert float(ref.norm()) > 0, f"{name}: reference gradient is zero, the test would prove nothing"
        rel = float((got[name].cpu() - ref).norm() / ref.norm())
        assert rel < 1e-3, f"{name}: relative error {rel:.2e}"


@pytest.mark.parametrize("variant", COMPOSITE_VARIANTS)
@pytest.mark.parametrize(("isotropic", "cameras", "feature_dim"), [(True, 1, 0), (False, 3, 3), (True, 3, 16)])
def test_every_variant_matches_dense_autograd(device, wsplat_settings, variant, isotropic, cameras, feature_dim):
    """Each compositing variant (whatever the device's default) against the dense reference's autograd."""

    wsplat_settings(composite=variant)
    scene = make_scene(isotropic=isotropic, cameras=cameras, feature_dim=feature_dim, background=True)
    cot = _cotangents(scene, feature_dim, cameras)
    _, want = _loss_and_grads(render_dense, scene, cot)
    _, got = _loss_and_grads(wsplat.render, scene.to(device), {k: v.to(device) for k, v in cot.items()})
    for name, ref in want.items():
        rel = float((got[name].cpu() - ref).norm() / ref.norm())
        assert rel < 1e-3, f"{variant} {name}: relative error {rel:.2e}"


@pytest.mark.parametrize("isotropic", [True, False], ids=["iso", "aniso"])
def test_dense_reference_passes_float64_gradcheck(isotropic):
    """The reference's own gradients are right: torch.autograd.gradcheck in float64 on a tiny scene."""
    scene = make_scene(n=4, width=12, height=10, isotropic=isotropic, feature_dim=2).to("cpu", torch.float64)
    names = ["means", "opacities", "colors", "camera_from_world", *scene.kwargs]

    def fn(*params):
        p = dict(zip(names, params))
        kw = {k: p[k] for k in scene.kwargs}
        out = render_dense(p["means"], p["opacities"], p["colors"], p["camera_from_world"], scene.K,
                           scene.width, scene.height, **kw)
        return out.color, out.depth, out.alpha, out.features

    inputs = [scene.means, scene.opacities, scene.colors, scene.camera_from_world, *scene.kwargs.values()]
    inputs = [t.detach().clone().requires_grad_(True) for t in inputs]
    assert torch.autograd.gradcheck(fn, inputs, eps=1e-6, atol=1e-5, rtol=1e-4)


@pytest.mark.parametrize("isotropic", [True, False], ids=["iso", "aniso"])
def test_gradients_match_finite_differences(device, isotropic):
    """Directional derivatives of the float32 renderer, by central differences accumulated in float64,
    match its analytic gradient for every parameter, camera_from_world included.

    The Gaussians are large and semi-transparent, so that no cutoff (3 sigma, alpha >= 1/255, T >= 1e-4,
    alpha <= 0.99) falls inside the image: the loss is smooth there and finite differences are exact
    up to O(step^2), where at a cutoff they would see a jump that no gradient describes.
    """
    scene = smooth_scene(isotropic).to(device)
    cot = {k: v.to(device) for k, v in _cotangents(scene, 2, 1, seed=3).items()}
    _, grads = _loss_and_grads(wsplat.render, scene, cot)
    gen = torch.Generator().manual_seed(7)
    for name, grad in grads.items():
        base = getattr(scene, name) if hasattr(scene, name) else scene.kwargs[name]
        direction = torch.randn(base.shape, generator=gen).to(device)
        if name == "camera_from_world":  # a general 3 x 4 direction, kept within wsplat's rigidity tolerance
            direction[3] = 0.0
            direction /= direction.abs().max()
        step = 1e-3 * float(base.abs().mean().clamp(min=0.05))

        def loss_at(t):
            shifted = scene.to(device)
            target = base + t * direction
            if hasattr(shifted, name):
                setattr(shifted, name, target)
            else:
                shifted.kwargs[name] = target
            out = wsplat.render(*shifted.args(), **shifted.kwargs)
            parts = [out.color * cot["color"], out.depth * cot["depth"], out.alpha * cot["alpha"], out.features * cot["features"]]
            return sum(float(p.double().sum()) for p in parts)

        numeric = (loss_at(step) - loss_at(-step)) / (2 * step)
        analytic = float((grad * direction).sum())
        assert abs(analytic) > 1e-3, f"{name}: analytic directional derivative vanishes"
        assert abs(numeric - analytic) <= 5e-3 * abs(analytic) + 1e-3, f"{name}: fd {numeric:.5f} vs {analytic:.5f}"


def smooth_scene(isotropic: bool):
    """Six large Gaussians near the optical axis whose ellipses all cover the whole 24 x 20 image."""
    scene = make_scene(n=6, width=24, height=20, isotropic=isotropic, feature_dim=2, background=True, seed=5)
    gen = torch.Generator().manual_seed(11)
    scene.means = torch.cat([(torch.rand(6, 2, generator=gen) - 0.5) * 0.2, 1.8 + 0.6 * torch.rand(6, 1, generator=gen)], 1)
    scene.opacities = 0.2 + 0.4 * torch.rand(6, generator=gen)
    if isotropic:
        scene.kwargs["radii"] = 0.45 + 0.15 * torch.rand(6, generator=gen)
    else:
        scene.kwargs["scales"] = 0.4 + 0.2 * torch.rand(6, 3, generator=gen)
    return scene


def test_gradients_flow_only_where_asked(device):
    """Tracking-style use: with only camera_from_world requiring grad, the render gives it a gradient."""
    scene = make_scene().to(device)
    view = scene.camera_from_world.clone().requires_grad_(True)
    out = wsplat.render(scene.means, scene.opacities, scene.colors, view, scene.K, scene.width, scene.height, **scene.kwargs)
    (out.color.sum() + out.depth.sum()).backward()
    assert view.grad is not None and float(view.grad.abs().sum()) > 0
    assert scene.means.grad is None


@pytest.mark.parametrize("variant", COMPOSITE_VARIANTS)
@pytest.mark.parametrize("only", ["camera_from_world", "means"])
def test_geometry_only_backward_matches_full(device, wsplat_settings, variant, only):
    """With no opacity or colour requiring grad, the backward skips their reductions (tracking's case):
    the camera or mean gradient must equal the one of a backward that computes everything."""

    wsplat_settings(composite=variant)
    scene = make_scene(n=60, feature_dim=3, cameras=2).to(device)
    cot = _cotangents(scene, 3, 2)
    cot = {k: v.to(device) for k, v in cot.items()}
    _, full = _loss_and_grads(wsplat.render, scene, cot)
    leaf = (scene.camera_from_world if only == "camera_from_world" else scene.means).detach().clone().requires_grad_(True)
    args = [scene.means, scene.opacities, scene.colors, scene.camera_from_world, scene.K, scene.width, scene.height]
    args[0 if only == "means" else 3] = leaf
    out = wsplat.render(*args, **scene.kwargs)
    loss = (out.color * cot["color"]).sum() + (out.depth * cot["depth"]).sum() + (out.alpha * cot["alpha"]).sum() \
        + (out.features * cot["features"]).sum()
    loss.backward()
    assert float(full[only].norm()) > 0
    assert float((leaf.grad - full[only]).norm() / full[only].norm()) < 1e-5


def test_two_renders_then_one_backward(device):
    """Two renders summed into one loss (mapping over several frames) give the sum of separate gradients."""
    scene = make_scene(cameras=2).to(device)
    views = scene.camera_from_world
    means = scene.means.clone().requires_grad_(True)
    total = 0
    for c in range(2):
        out = wsplat.render(means, scene.opacities, scene.colors, views[c], scene.K, scene.width, scene.height, **scene.kwargs)
        total = total + (out.color ** 2).sum()
    total.backward()
    batched = scene.means.clone().requires_grad_(True)
    out = wsplat.render(batched, scene.opacities, scene.colors, views, scene.K, scene.width, scene.height, **scene.kwargs)
    (out.color ** 2).sum().backward()
    assert torch.allclose(means.grad, batched.grad, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("asked", [("camera_from_world",), ("scales", "quats"), ("means", "camera_from_world"),
                                   ("radii",), ("means", "radii", "camera_from_world")])
def test_projection_backward_forms_match_full(device, asked):
    """The projection backward compiles the camera reduction or the per-Gaussian gradients out when they
    are not asked for (mapping has no camera gradient, tracking only one): what is asked must equal a
    full backward's, on two cameras (both block reductions and all atomics), isotropic where radii are
    asked and anisotropic otherwise."""
    isotropic = "radii" in asked
    scene = make_scene(n=60, isotropic=isotropic, cameras=2).to(device)
    cot = {k: v.to(device) for k, v in _cotangents(scene, 0, 2).items()}
    _, full = _loss_and_grads(wsplat.render, scene, cot)
    values = {"means": scene.means, "camera_from_world": scene.camera_from_world, **scene.kwargs}
    shape_names = ("radii",) if isotropic else ("scales", "quats")
    leaves = {k: values[k].detach().clone().requires_grad_(k in asked) for k in ("means", "camera_from_world", *shape_names)}
    out = wsplat.render(leaves["means"], scene.opacities, scene.colors, leaves["camera_from_world"], scene.K,
                        scene.width, scene.height, **{k: leaves[k] for k in shape_names})
    ((out.color * cot["color"]).sum() + (out.depth * cot["depth"]).sum() + (out.alpha * cot["alpha"]).sum()).backward()
    for name, leaf in leaves.items():
        if name not in asked:
            assert leaf.grad is None
            continue
        assert float(full[name].norm()) > 0
        assert float((leaf.grad - full[name]).norm() / full[name].norm()) < 1e-5, name


def test_outputs_left_out_of_the_loss_count_as_zero_gradients(device):
    """Outputs the loss does not use reach the backward as None (no zero-filled gradients are made):
    the gradients must equal those of a loss that uses them with weight zero, twice in a row (the
    shared zero gradients must stay zero)."""
    import wsplat.torch_bridge as bridge

    scene = make_scene(n=60, feature_dim=2).to(device)
    for _ in range(2):
        _, only_depth = _loss_and_grads(wsplat.render, scene, {"color": 0.0, "depth": 1.0, "alpha": 0.0, "features": 0.0})
        leaves = {k: v.detach().clone().requires_grad_(True) for k, v in
                  {"means": scene.means, "opacities": scene.opacities, "colors": scene.colors}.items()}
        out = wsplat.render(leaves["means"], leaves["opacities"], leaves["colors"], scene.camera_from_world, scene.K,
                            scene.width, scene.height, **scene.kwargs)
        out.depth.sum().backward()
        for name, leaf in leaves.items():
            assert torch.allclose(leaf.grad, only_depth[name], rtol=1e-5, atol=1e-7), name
    assert bridge._zero_gradients and all(float(z.abs().sum()) == 0 for z in bridge._zero_gradients.values())
