"""GaussianSplats: the anisotropic container and its conversions from and to GaussianMap."""

import pytest
import torch

from neds_slam.export import ExportError, GaussianSplats
from neds_slam.export.splats import as_splats

from tests.neds_slam.export.export_fixtures import make_map


def test_from_map_gives_equal_scales_and_identity_rotation():
    """A radius r becomes scales (r, r, r) and the identity quaternion; other quantities carry over."""
    gmap = make_map(10, feature_dim=2, labels=True)
    splats = GaussianSplats.from_map(gmap)
    torch.testing.assert_close(splats.scales, gmap.radii[:, None].expand(10, 3), rtol=1e-6, atol=0)
    assert torch.equal(splats.log_scales, gmap.log_radii[:, None].expand(10, 3))
    assert torch.equal(splats.quats, torch.tensor([[1.0, 0, 0, 0]]).expand(10, 4))
    assert torch.equal(splats.opacity_logits, gmap.opacity_logits)
    assert torch.equal(splats.colors, gmap.colors) and torch.equal(splats.features, gmap.features)
    assert torch.equal(splats.labels, gmap.labels)
    assert splats.is_isotropic()


def test_to_map_round_trip():
    """map -> splats -> map keeps radii, opacities, colors, features and labels."""
    gmap = make_map(12, feature_dim=3, labels=True)
    back = GaussianSplats.from_map(gmap).to_map()
    assert back.num_gaussians == 12
    torch.testing.assert_close(back.radii, gmap.radii, rtol=1e-6, atol=0)
    torch.testing.assert_close(back.opacities, gmap.opacities, rtol=1e-6, atol=1e-7)
    assert torch.equal(back.means, gmap.means) and torch.equal(back.colors, gmap.colors)
    assert torch.equal(back.features, gmap.features) and torch.equal(back.labels, gmap.labels)


def test_to_map_refuses_anisotropic():
    """Unequal scales cannot become an isotropic map without loss: ExportError."""
    splats = GaussianSplats.from_map(make_map(4))
    aniso = GaussianSplats(splats.means, splats.log_scales + torch.tensor([0.0, 0.5, 0.0]), splats.quats,
                           splats.opacity_logits, splats.colors)
    assert not aniso.is_isotropic()
    with pytest.raises(ExportError, match="anisotropic"):
        aniso.to_map()


def test_shape_errors_name_the_argument():
    """A wrongly shaped tensor raises ValueError naming it."""
    n = 5
    with pytest.raises(ValueError, match="quats"):
        GaussianSplats(torch.zeros(n, 3), torch.zeros(n, 3), torch.zeros(n, 3), torch.zeros(n), torch.zeros(n, 3))
    with pytest.raises(ValueError, match="labels"):
        GaussianSplats(torch.zeros(n, 3), torch.zeros(n, 3), torch.zeros(n, 4), torch.zeros(n), torch.zeros(n, 3),
                       labels=torch.zeros(n, dtype=torch.int32))


def test_unit_quats_normalises_and_replaces_zero():
    """unit_quats divides by the norm and turns a zero quaternion into the identity."""
    quats = torch.tensor([[2.0, 0, 0, 0], [0, 0, 0, 0], [0, 3.0, 4.0, 0]])
    splats = GaussianSplats(torch.zeros(3, 3), torch.zeros(3, 3), quats, torch.zeros(3), torch.zeros(3, 3))
    expected = torch.tensor([[1.0, 0, 0, 0], [1.0, 0, 0, 0], [0, 0.6, 0.8, 0]])
    torch.testing.assert_close(splats.unit_quats, expected)


def test_as_splats_rejects_other_types():
    """as_splats accepts a map or splats and names the argument otherwise."""
    splats = GaussianSplats.from_map(make_map(3))
    assert as_splats(splats) is splats
    with pytest.raises(TypeError, match="map_or_splats"):
        as_splats(object())
