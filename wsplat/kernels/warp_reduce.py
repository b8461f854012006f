"""Warp-level (32-lane) reductions and a native float atomic max, through native snippets.

On CUDA, lanes of a warp that touch the same Gaussian sum their gradients with shuffles and one lane
adds the sum to global memory: one atomic per warp instead of one per pixel. On the CPU a block is a
single thread, so each "warp" is one lane and these reduce to the identity.
Callers must reach them with the whole warp converged (no per-lane early exit before the call).
"""

import warp as wp


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
    float v = x;
    v += __shfl_xor_sync(0xffffffffu, v, 16);
    v += __shfl_xor_sync(0xffffffffu, v, 8);
    v += __shfl_xor_sync(0xffffffffu, v, 4);
    v += __shfl_xor_sync(0xffffffffu, v, 2);
    v += __shfl_xor_sync(0xffffffffu, v, 1);
    return v;
#else
    return x;
#endif
"""
)
def warp_sum(x: float) -> float:
    """Sum of x over the 32 lanes of the warp, returned to every lane."""
    ...


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
    return __any_sync(0xffffffffu, flag) ? 1 : 0;
#else
    return flag;
#endif
"""
)
def warp_any(flag: int) -> int:
    """1 if flag is non-zero in any lane of the warp."""
    ...


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
    return (int)(threadIdx.x & 31);
#else
    return 0;
#endif
"""
)
def warp_lane() -> int:
    """This thread's lane within its warp (0 on the CPU)."""
    ...


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
    atomicMax(reinterpret_cast<int*>(wp::address(arr, i)), __float_as_int(value));
#else
    float* p = wp::address(arr, i);
    if (value > *p) *p = value;
#endif
"""
)
def atomic_max_nonnegative(arr: wp.array(dtype=float), i: int, value: float):
    """arr[i] = max(arr[i], value) for non-negative floats, as one native integer atomicMax.

    Non-negative IEEE floats order like their bit patterns as signed ints, so the hardware's integer
    atomicMax is exact here; Warp's float atomic_max is a compare-and-swap loop, which serialises
    badly when the lanes of a warp hit the same Gaussian together.
    """
    ...
