"""wsplat.launcher: replayed launches compute what wp.launch does, refuse mis-shaped arrays, keep nothing
alive, on the packed and on the public path alike."""

import gc
import weakref

import pytest
import torch
import warp as wp

from wsplat import launcher, settings

pytestmark = pytest.mark.usefixtures("launch_path")


@pytest.fixture(params=launcher.PATHS, autouse=False)
def launch_path(request):
    """Runs the test with launches filled on each path (the packed one only where this Warp allows it)."""
    if request.param == "packed" and launcher._internals.packed_path_problems():
        pytest.skip("the packed path is not available on this Warp (test_warp_internals.py says why)")
    with settings.overridden(launch=request.param):
        assert launcher.launch_path() == request.param
        yield request.param


@wp.kernel(enable_backward=False)
def scaled_rows(x: wp.array(dtype=wp.vec3), scale: float, offset: int, out: wp.array(dtype=float)):
    i = wp.tid()
    v = x[i]
    out[i] = scale * (v[0] + 2.0 * v[1] + 3.0 * v[2]) + float(offset)


@wp.kernel(enable_backward=False)
def block_sums(x: wp.array(dtype=float), out: wp.array(dtype=float)):
    block, lane = wp.tid()
    value = x[block * wp.block_dim() + lane]
    total = wp.tile_sum(wp.tile(value))
    if lane == 0:
        out[block] = wp.tile_extract(total, 0)


def _expected(x, scale, offset):
    return scale * (x[:, 0] + 2 * x[:, 1] + 3 * x[:, 2]) + offset


def test_replays_match_fresh_arguments(device):
    """Each replay uses its own buffers, sizes and scalars: results equal the formula every time, with
    the size repeated (a replay keeps the last launch bounds) and changed back."""
    wp_device = launcher.warp_device(device)
    view = launcher.array_view
    for n, scale, offset in ((5, 1.0, 0), (17, -2.5, 3), (17, 2.0, 1), (1, 0.5, -7), (5, 3.0, 2)):
        x = torch.randn(n, 3, device=device)
        out = torch.full((n,), float("nan"), device=device)
        with launcher.warp_on_torch_stream(device):
            launcher.launch(scaled_rows, (n,), [view(x, wp.vec3), scale, offset], [view(out)], wp_device)
        torch.testing.assert_close(out, _expected(x, scale, offset))


def test_tiled_replay_sums_blocks(device):
    """A tiled launch (block dimension appended) replays with a new grid size."""
    block = 32 if device.type == "cuda" else 1
    for blocks in (3, 5):
        x = torch.randn(blocks * block, device=device)
        out = torch.full((blocks,), float("nan"), device=device)
        with launcher.warp_on_torch_stream(device):
            launcher.launch(block_sums, (blocks,), [launcher.array_view(x)], [launcher.array_view(out)],
                            launcher.warp_device(device), block_dim=block, tiled=True)
        torch.testing.assert_close(out, x.view(blocks, block).sum(1), rtol=1e-5, atol=1e-5)


def test_wrong_dimensionality_is_refused():
    """A 2-d descriptor for a 1-d argument is an error naming the argument, not an out-of-bounds read."""
    cpu = launcher.warp_device(torch.device("cpu"))
    x = torch.randn(4, 3)
    out = torch.zeros(2, 2)
    slot = 54321  # a key of its own: the first launch records the command, the ones below replay it
    launcher.launch(scaled_rows, (4,), [launcher.array_view(x, wp.vec3), 1.0, 0], [launcher.array_view(torch.zeros(4))],
                    cpu, slot=slot)
    with pytest.raises(ValueError, match="'out' expects a 1-d array"):
        launcher.launch(scaled_rows, (4,), [launcher.array_view(x, wp.vec3), 1.0, 0], [launcher.array_view(out)], cpu,
                        slot=slot)
    with pytest.raises(ValueError, match="expected 4 arguments"):
        launcher.launch(scaled_rows, (4,), [launcher.array_view(x, wp.vec3), 1.0], [launcher.array_view(out)], cpu,
                        slot=slot)
    with pytest.raises(ValueError, match="'out' expects a 1-d array"):  # and when recording (an unused key)
        launcher.launch(scaled_rows, (4,), [launcher.array_view(x, wp.vec3), 1.0, 0], [launcher.array_view(out)], cpu,
                        slot=slot + 1)
    with pytest.raises(ValueError, match="expected 4 arguments"):
        launcher.launch(scaled_rows, (4,), [launcher.array_view(x, wp.vec3), 1.0], [launcher.array_view(out)], cpu,
                        slot=slot + 2)


def test_launch_keeps_no_buffer_alive(launch_path):
    """After a launch the recorded command holds no reference to the arguments' tensors: neither those of
    the call that recorded it (Warp's command keeps its first argument list) nor those of a replay."""
    cpu = launcher.warp_device(torch.device("cpu"))
    slot = 12345 + launcher.PATHS.index(launch_path)  # a key of its own, so the first launch below records
    x = torch.randn(8, 3)
    out = torch.zeros(8)
    first_alive = [weakref.ref(x), weakref.ref(out)]
    launcher.launch(scaled_rows, (8,), [launcher.array_view(x, wp.vec3), 1.0, 0], [launcher.array_view(out)], cpu,
                    slot=slot)
    torch.testing.assert_close(out, _expected(x, 1.0, 0))
    del x, out
    gc.collect()
    assert [ref() for ref in first_alive] == [None, None]
    x2, out2 = torch.randn(8, 3), torch.zeros(8)
    alive = weakref.ref(out2)
    launcher.launch(scaled_rows, (8,), [launcher.array_view(x2, wp.vec3), 1.0, 0], [launcher.array_view(out2)], cpu,
                    slot=slot)
    torch.testing.assert_close(out2, _expected(x2, 1.0, 0))
    del x2, out2
    gc.collect()
    assert alive() is None


def test_warp_arrays_and_empty_grids():
    """A wp.array argument on a replay is packed as wp.launch would; an empty grid launches nothing."""
    cpu = launcher.warp_device(torch.device("cpu"))
    x = torch.randn(6, 3)
    out = torch.zeros(6)
    launcher.launch(scaled_rows, (6,), [launcher.array_view(x, wp.vec3), 1.0, 0], [launcher.array_view(out)], cpu)
    out_wp = wp.zeros(6, dtype=float, device="cpu")
    launcher.launch(scaled_rows, (6,), [wp.from_torch(x, dtype=wp.vec3), 2.0, 1], [out_wp], cpu)
    torch.testing.assert_close(wp.to_torch(out_wp), _expected(x, 2.0, 1))
    untouched = torch.full((6,), 5.0)
    launcher.launch(scaled_rows, (0,), [launcher.array_view(x, wp.vec3), 1.0, 0], [launcher.array_view(untouched)], cpu)
    assert torch.all(untouched == 5.0)
