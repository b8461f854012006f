"""wsplat.render's forward pass against the dense pure-torch reference."""

import pytest
import torch

import wsplat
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


def test_composite_variants_agree(device, monkeypatch):
    """The simple and the shared-memory, warp-reduced compositing give the same images and gradients."""
    import wsplat.rasterize as rasterize

    scene = make_scene(n=150, width=50, height=40, feature_dim=3, cameras=2).to(device)
    results = {}
    for variant in ("simple", "warp"):
        monkeypatch.setattr(rasterize, "COMPOSITE_VARIANT", variant)
        means = scene.means.clone().requires_grad_(True)
        out = wsplat.render(means, *scene.args()[1:], **scene.kwargs)
        (out.color.square().sum() + out.depth.sum() + out.features.sum()).backward()
        results[variant] = (out.color, out.depth, out.features, out.visibility, means.grad)
    for variant in ("warp",):
        for a, b in zip(results["simple"][:4], results[variant][:4]):
            assert torch.allclose(a, b, atol=1e-6, rtol=1e-5), variant
        # Gradients are sums of atomics whose order differs between variants (and runs) on CUDA.
        grad, ref = results[variant][4], results["simple"][4]
        assert float((grad - ref).norm() / ref.norm()) < 1e-5, variant
