"""GaussianMap: growth with capacity doubling, compaction, Adam state following the rows, save/load."""

import pytest
import torch

from neds_slam.slam.map.gaussian_map import GaussianMap


def _random_rows(n: int, device, feature_dim: int = 0, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    rows = dict(means=torch.randn(n, 3, generator=g), radii=torch.rand(n, generator=g) * 0.1 + 0.01,
                opacities=torch.rand(n, generator=g) * 0.8 + 0.1, colors=torch.rand(n, 3, generator=g))
    if feature_dim:
        rows["features"] = torch.randn(n, feature_dim, generator=g)
    return {k: v.to(device) for k, v in rows.items()}


def test_from_tensors_round_trips_activations(device):
    """from_tensors stores log radii and opacity logits whose activations give back the inputs."""
    rows = _random_rows(10, device, feature_dim=3)
    labels = torch.arange(10, device=device)
    gmap = GaussianMap.from_tensors(**rows, labels=labels)
    assert gmap.num_gaussians == 10 and gmap.feature_dim == 3 and gmap.device.type == device.type
    torch.testing.assert_close(gmap.radii, rows["radii"])
    torch.testing.assert_close(gmap.opacities, rows["opacities"])
    torch.testing.assert_close(gmap.means, rows["means"])
    torch.testing.assert_close(gmap.features, rows["features"])
    assert torch.equal(gmap.labels, labels)


def test_append_doubles_capacity_and_keeps_old_rows(device):
    """Appending past the capacity grows the storage at least twofold and keeps earlier rows intact."""
    gmap = GaussianMap(device=device, capacity=4)
    first, second = _random_rows(3, device, seed=1), _random_rows(5, device, seed=2)
    gmap.append(**first)
    assert gmap.capacity == 4
    gmap.append(**second)
    assert gmap.num_gaussians == 8 and gmap.capacity >= 8
    torch.testing.assert_close(gmap.means[:3], first["means"])
    torch.testing.assert_close(gmap.means[3:], second["means"])


def test_remove_all_but_compacts_parameters_and_adam_state(device):
    """Removing rows moves the kept rows' parameters and Adam moments together."""
    gmap = GaussianMap.from_tensors(**_random_rows(6, device))
    grads = {"means": torch.arange(18.0, device=device).view(6, 3)}
    gmap.adam_step(grads, {"means": 0.1})
    moments_before = gmap._store["exp_avg/means"][:6].clone()
    means_before = gmap.means.clone()
    mask = torch.tensor([True, False, True, False, False, True], device=device)
    assert gmap.remove_all_but(mask) == 3
    assert gmap.num_gaussians == 3
    torch.testing.assert_close(gmap.means, means_before[mask])
    torch.testing.assert_close(gmap._store["exp_avg/means"][:3], moments_before[mask])


def test_adam_step_matches_torch_adam(device):
    """Three steps of the map's Adam equal torch.optim.Adam on the same gradients."""
    rows = _random_rows(5, device)
    gmap = GaussianMap.from_tensors(**rows)
    reference = rows["means"].clone().requires_grad_(True)
    optimizer = torch.optim.Adam([reference], lr=0.01, eps=1e-15)
    for k in range(3):
        grad = torch.randn(5, 3, generator=torch.Generator().manual_seed(k)).to(device)
        gmap.adam_step({"means": grad}, {"means": 0.01})
        reference.grad = grad
        optimizer.step()
    torch.testing.assert_close(gmap.means, reference.detach())


def test_new_rows_get_fresh_adam_state(device):
    """A Gaussian appended after some steps starts at step 0 with zero moments."""
    gmap = GaussianMap.from_tensors(**_random_rows(2, device))
    gmap.adam_step({"colors": torch.ones(2, 3, device=device)}, {"colors": 0.01})
    gmap.append(**_random_rows(1, device))
    assert gmap._store["adam_step"][:3].tolist() == [1.0, 1.0, 0.0]
    assert float(gmap._store["exp_avg/colors"][2].abs().sum()) == 0.0


def test_leaf_parameters_share_storage(device):
    """Gradients flow into leaf views of the storage and adam_step updates what the views see."""
    gmap = GaussianMap.from_tensors(**_random_rows(4, device))
    params = gmap.leaf_parameters()
    loss = gmap.render_from_parameters(params).means.sum()
    loss.backward()
    assert torch.equal(params["means"].grad, torch.ones(4, 3, device=device))
    before = params["means"].detach().clone()
    gmap.adam_step({"means": params["means"].grad}, {"means": 0.5})
    torch.testing.assert_close(params["means"].detach(), before - 0.5)


def test_save_load_round_trip(tmp_path, device):
    """save/load reproduces every quantity, with and without the optimiser state."""
    gmap = GaussianMap.from_tensors(**_random_rows(7, device, feature_dim=2), labels=torch.arange(7, device=device))
    gmap.adam_step({"means": torch.ones(7, 3, device=device)}, {"means": 0.1})
    gmap.save(tmp_path / "map.pt", include_optimizer=True)
    loaded = GaussianMap.load(tmp_path / "map.pt", device=device)
    assert loaded.num_gaussians == 7 and loaded.feature_dim == 2
    for name in gmap._store:
        torch.testing.assert_close(loaded._store[name][:7], gmap._store[name][:7])
    assert gmap.size_mb() == pytest.approx(7 * (3 + 1 + 1 + 3 + 2) * 4 / 1e6 + 7 * 8 / 1e6)


def test_bad_shapes_name_the_argument():
    """append rejects a wrongly shaped argument with an error that names it."""
    gmap = GaussianMap()
    with pytest.raises(ValueError, match="colors"):
        gmap.append(torch.zeros(2, 3), torch.ones(2), torch.ones(2) * 0.5, torch.zeros(2, 4))


def test_feature_range_keeps_codes_in_unit_interval(tmp_path, device):
    """A map made with feature_range (0, 1) (semantic codes) never steps a feature outside it, and keeps
    the range through save and load; without a range features move freely."""
    n = 32
    bounded = GaussianMap(3, device=device, feature_range=(0.0, 1.0))
    free = GaussianMap(3, device=device)
    codes = torch.rand(n, 3, device=device)
    for gmap in (bounded, free):
        gmap.append(torch.randn(n, 3, device=device), torch.full((n,), 0.1, device=device),
                    torch.full((n,), 0.5, device=device), torch.rand(n, 3, device=device), codes)
        for _ in range(20):  # a large, one-signed step pushes every code past the ends
            gmap.adam_step({"features": torch.sign(torch.randn(n, 3, device=device))}, {"features": 0.2})
    assert float(bounded.features.min()) >= 0.0 and float(bounded.features.max()) <= 1.0
    assert float(free.features.min()) < 0.0 or float(free.features.max()) > 1.0
    bounded.save(tmp_path / "m.pt")
    assert GaussianMap.load(tmp_path / "m.pt").feature_range == (0.0, 1.0)
    with pytest.raises(ValueError, match="feature_range"):
        GaussianMap(3, feature_range=(1.0, 0.0))


def test_anchors_follow_their_gaussians_through_growth_remove_and_save(tmp_path, device):
    """A map with anchors keeps each Gaussian's anchor through capacity growth, removal (compaction) and a
    save/load round trip; appends without anchors get -1."""
    gmap = GaussianMap(device=device, capacity=4, with_anchors=True)
    gmap.append(**_random_rows(3, device, seed=1), anchors=torch.tensor([5, 5, 9], device=device))
    gmap.append(**_random_rows(4, device, seed=2))  # past the capacity, anchors unknown
    assert gmap.anchors.tolist() == [5, 5, 9, -1, -1, -1, -1] and gmap.anchors.dtype == torch.int64
    means = gmap.means.clone()
    gmap.remove(torch.tensor([True, False, False, True, False, True, False], device=device))
    assert gmap.anchors.tolist() == [5, 9, -1, -1]
    torch.testing.assert_close(gmap.means, means[[1, 2, 4, 6]])
    gmap.save(tmp_path / "map.pt")
    loaded = GaussianMap.load(tmp_path / "map.pt", device=device)
    assert loaded.anchors.tolist() == [5, 9, -1, -1]
    torch.testing.assert_close(loaded.means, gmap.means)


def test_a_map_without_anchors_writes_the_state_it_wrote_before():
    """Without with_anchors the state_dict has exactly the keys of a map before anchors existed, the size
    is unchanged, and such a state (an old map.pt) loads as a map without anchors."""
    gmap = GaussianMap.from_tensors(**_random_rows(5, "cpu"))
    state = gmap.state_dict()
    assert set(state) == {"format_version", "feature_dim", "with_labels", "feature_range", "num_gaussians", "tensors"}
    assert set(state["tensors"]) == {"means", "log_radii", "opacity_logits", "colors"}
    assert gmap.anchors is None and gmap.size_mb() == pytest.approx(5 * (3 + 1 + 1 + 3) * 4 / 1e6)
    anchored = GaussianMap(with_anchors=True)
    anchored.append(**_random_rows(5, "cpu"), anchors=torch.arange(5))
    assert anchored.size_mb() == gmap.size_mb()  # anchors are bookkeeping, not the map's content
    assert GaussianMap.from_state_dict(state).anchors is None
    assert GaussianMap.from_state_dict(anchored.state_dict()).anchors.tolist() == [0, 1, 2, 3, 4]
    with pytest.raises(ValueError, match="anchors"):
        gmap.append(**_random_rows(1, "cpu"), anchors=torch.zeros(1, dtype=torch.int64))
