"""A Warp upgrade that changes an internal wsplat relies on fails here, naming it (not as a slow or wrong
render elsewhere)."""

import warp as wp

from wsplat import warp_internals


def test_every_warp_internal_wsplat_relies_on_holds():
    found = warp_internals.problems()
    assert not found, f"warp-lang {wp.config.version}:\n" + "\n".join(found)


def test_a_changed_internal_is_reported_by_name(monkeypatch):
    """The check itself can fail: a sort reading an attribute the duck-typed buffer lacks is named."""
    import wsplat.sorting as sorting

    monkeypatch.setattr(sorting._SortBuffer, "__slots__", ("device", "dtype", "size", "_tensor"))
    assert any("keys/values.ptr" in problem for problem in warp_internals.problems())
