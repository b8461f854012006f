"""A Warp upgrade that changes an internal wsplat relies on fails here, naming it (not as a slow or wrong
render elsewhere); on a Warp version the internals were not checked on, the launcher takes the public
path by itself and renders the same images."""

import pytest
import torch
import warp as wp

import wsplat
from tests.wsplat.dense_reference import render_dense
from tests.wsplat.scenes import make_scene
from wsplat import launcher, settings, warp_internals


def test_every_warp_internal_wsplat_relies_on_holds():
    """Every internal the packed path uses (descriptor layout, launch slots, the sort's reads) is there."""
    found = warp_internals.problems()
    assert not found, f"warp-lang {wp.config.version}:\n" + "\n".join(found)


def test_a_changed_internal_is_reported_by_name(monkeypatch):
    """The check itself can fail: a sort reading an attribute the duck-typed buffer lacks is named, and
    the packed path is then refused."""
    monkeypatch.setattr(warp_internals.SortBuffer, "__slots__", ("device", "dtype", "size", "_tensor"))
    assert any("keys/values.ptr" in problem for problem in warp_internals.problems())
    assert any("keys/values.ptr" in problem for problem in warp_internals.packed_path_problems())


def test_this_warp_takes_the_path_its_version_allows():
    """On a Warp version listed in PACKED_VERSIONS the automatic choice is the packed path; on any other,
    the public one."""
    with settings.overridden(launch=None):
        expected = "packed" if warp_internals.version_has_packed_path() else "public"
        assert launcher.launch_path() == expected, f"warp-lang {wp.config.version}"


def test_an_unknown_warp_version_falls_back_to_the_public_path(monkeypatch):
    """With Warp reporting a version the internals were not checked on, the automatic choice is the
    public path, asking for the packed one (configured, or WSPLAT_LAUNCH) is refused naming the version,
    and a render with gradients matches the dense reference and, bit for bit, a render on the packed path."""
    scene = make_scene(n=50, feature_dim=2)

    def render_with_grad():
        means = scene.means.clone().requires_grad_(True)
        out = wsplat.render(means, *scene.args()[1:], **scene.kwargs)
        (out.color.square().sum() + out.depth.sum() + out.features.sum()).backward()
        return out, means.grad

    with settings.overridden(launch="packed"):
        packed_out, packed_grad = render_with_grad()
    monkeypatch.setattr(wp.config, "version", "9.0.0")
    with settings.overridden(launch=None):
        assert launcher.launch_path() == "public"
        with pytest.raises(ValueError, match=r"launch: .*9\.0\.0 is not in warp_internals.PACKED_VERSIONS"):
            settings.configure(launch="packed")
        out, grad = render_with_grad()
    monkeypatch.setattr(settings, "_configured", None)  # as in a fresh process: the environment is read
    monkeypatch.setenv("WSPLAT_LAUNCH", "packed")
    with pytest.raises(ValueError, match=r"WSPLAT_LAUNCH: launch: .*9\.0\.0"):
        settings.current()
    reference = render_dense(*scene.args(), **scene.kwargs)
    assert (out.color.detach() - reference.color).abs().max() < 1e-4
    for name in ("color", "depth", "alpha", "features", "visibility", "radii_px"):
        assert torch.equal(getattr(out, name), getattr(packed_out, name)), name
    assert torch.equal(grad, packed_grad)
