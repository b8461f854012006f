"""wsplat.visibility (the visibility-only pass) against the full render and the dense reference."""

import pytest
import torch

import wsplat
from tests.wsplat.dense_reference import render_dense
from tests.wsplat.scenes import make_scene


@pytest.mark.parametrize("isotropic", [True, False], ids=["iso", "aniso"])
@pytest.mark.parametrize("cameras", [1, 3])
def test_visibility_only_matches_full_render(device, isotropic, cameras):
    """visibility and radii_px equal those of wsplat.render of the same scene, and the dense reference's."""
    scene = make_scene(isotropic=isotropic, cameras=cameras).to(device)
    full = wsplat.render(*scene.args(), **scene.kwargs)
    geometry = {k: v for k, v in scene.kwargs.items() if k in ("radii", "scales", "quats")}
    only = wsplat.visibility(scene.means, scene.opacities, scene.camera_from_world, scene.K, scene.width,
                             scene.height, **geometry)
    assert only.visibility.shape == full.visibility.shape
    assert torch.equal(only.radii_px, full.radii_px)
    assert (only.visibility - full.visibility).abs().max() < 1e-6
    ref = render_dense(*make_scene(isotropic=isotropic, cameras=cameras).args(),
                       **make_scene(isotropic=isotropic, cameras=cameras).kwargs)
    assert (only.visibility.cpu() - ref.visibility).abs().max() < 1e-4
    assert float(only.visibility.max()) > 0.3, "the scene should be seen"


def test_visibility_is_occlusion_aware(device):
    """A small Gaussian straight behind two large opaque ones gets ~0 visibility; moved aside it is seen."""
    K = torch.tensor([[40.0, 0, 20], [0, 40.0, 15], [0, 0, 1]])
    means = torch.tensor([[0.0, 0.0, 2.0], [0.0, 0.0, 2.05], [0.0, 0.0, 3.0]])
    radii = torch.tensor([0.3, 0.3, 0.02])
    opacities = torch.tensor([0.99, 0.99, 0.9])
    hidden = wsplat.visibility(means.to(device), opacities.to(device), torch.eye(4, device=device), K.to(device), 40, 30,
                               radii=radii.to(device)).visibility.cpu()
    assert hidden[0] > 0.9 and hidden[2] < 1e-3
    means[2, 0] = 1.2
    seen = wsplat.visibility(means.to(device), opacities.to(device), torch.eye(4, device=device), K.to(device), 40, 30,
                             radii=radii.to(device)).visibility.cpu()
    assert seen[2] > 0.5


def test_visibility_needs_no_grad_and_records_none(device):
    """Inputs that require grad are fine; the outputs carry no autograd history."""
    scene = make_scene(n=10).to(device)
    means = scene.means.clone().requires_grad_(True)
    out = wsplat.visibility(means, scene.opacities, scene.camera_from_world, scene.K, scene.width, scene.height,
                            radii=scene.kwargs["radii"])
    assert not out.visibility.requires_grad and out.visibility.grad_fn is None


def test_visibility_checks_its_arguments():
    scene = make_scene(n=5)
    with pytest.raises(ValueError, match="opacities"):
        wsplat.visibility(scene.means, scene.opacities[:3], scene.camera_from_world, scene.K, scene.width, scene.height,
                          radii=scene.kwargs["radii"])
    with pytest.raises(ValueError, match="radii"):
        wsplat.visibility(scene.means, scene.opacities, scene.camera_from_world, scene.K, scene.width, scene.height)


def test_visibility_of_an_empty_map(device):
    out = wsplat.visibility(torch.zeros(0, 3, device=device), torch.zeros(0, device=device),
                            torch.eye(4, device=device)[None].repeat(2, 1, 1), torch.eye(3, device=device), 16, 16,
                            radii=torch.zeros(0, device=device))
    assert out.visibility.shape == (2, 0)
