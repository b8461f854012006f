"""What the CUDA build of the compositing backward is asked for, checked in the PTX NVRTC emits (this runs
without a GPU): the occupancy request of the default variant reaches the compiler, and only where it paid."""

import pytest
import warp as wp

import wsplat.variants as variants
from wsplat.kernels.composite_batched import composite_tiles_culled_kernel, composite_tiles_culled_backward_kernel


def _ptx(kernel, tmp_path) -> str:
    wp.compile_aot_module(kernel.module, arch=90, module_dir=tmp_path, use_ptx=True)  # PyPI's Warp has NVRTC
    return "".join(p.read_text(errors="replace") for p in tmp_path.glob("*.ptx"))


def test_bounded_backward_asks_for_three_blocks_per_sm(tmp_path):
    kernel = composite_tiles_culled_backward_kernel(3, 256, True, min_blocks_per_sm=3)
    text = _ptx(kernel, tmp_path)
    assert ".maxntid 256, 1, 1" in text
    assert ".minnctapersm 3" in text


def test_unbounded_backward_leaves_registers_to_the_compiler(tmp_path):
    text = _ptx(composite_tiles_culled_backward_kernel(3, 256, True), tmp_path)
    assert ".entry" in text and ".minnctapersm" not in text


def test_occupancy_request_applies_only_up_to_the_measured_channel_count():
    default = variants.BATCHED_VARIANTS["culled"]
    assert default.backward_min_blocks_per_sm == 3
    assert variants.backward_min_blocks(default, variants.BOUNDED_BACKWARD_MAX_CHANNELS) == 3
    assert variants.backward_min_blocks(default, variants.BOUNDED_BACKWARD_MAX_CHANNELS + 1) == 0
    assert variants.backward_min_blocks(variants.BatchedVariant(), 3) == 0


def test_forward_occupancy_request_reaches_the_compiler(tmp_path):
    text = _ptx(composite_tiles_culled_kernel(3, 256, min_blocks_per_sm=5), tmp_path)
    assert ".maxntid 256, 1, 1" in text and ".minnctapersm 5" in text


def test_negative_occupancy_request_is_refused():
    with pytest.raises(ValueError, match="min_blocks_per_sm"):
        composite_tiles_culled_kernel(3, 256, min_blocks_per_sm=-1)


def test_narrow_blocks_keep_the_register_cap_of_the_same_threads_per_sm(tmp_path):
    """Three 256-thread blocks' worth of threads per SM is twelve 64-thread blocks: the same register cap."""
    kernel = composite_tiles_culled_backward_kernel(3, 256, True, min_blocks_per_sm=3, block_threads=64)
    text = _ptx(kernel, tmp_path)
    assert ".maxntid 64, 1, 1" in text and ".minnctapersm 12" in text


def test_block_width_must_divide_a_tile():
    with pytest.raises(ValueError, match="block_threads"):
        composite_tiles_culled_kernel(3, 256, min_blocks_per_sm=6, block_threads=96)
    with pytest.raises(ValueError, match="multiple of 32"):
        composite_tiles_culled_kernel(3, 250)
    with pytest.raises(ValueError, match="block_threads must divide"):
        variants.BatchedVariant(block_threads=96)
