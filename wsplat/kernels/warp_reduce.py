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


def _butterfly_int_snippet(op: str) -> str:
    """CUDA/C++ reducing the int x over the warp with `op` (min or max) in five xor shuffles; the CPU's
    one-lane warp returns x."""
    steps = "".join(f"    v = {op}(v, __shfl_xor_sync(0xffffffffu, v, {offset}));\n" for offset in (16, 8, 4, 2, 1))
    return f"\n#if defined(__CUDA_ARCH__)\n    int v = x;\n{steps}    return v;\n#else\n    return x;\n#endif\n"


@wp.func_native(_butterfly_int_snippet("max"))
def warp_max_int(x: int) -> int:
    """Largest x over the 32 lanes of the warp, returned to every lane."""
    ...


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
    unsigned v = __float_as_uint(x);
#if __CUDA_ARCH__ >= 800
    v = __reduce_max_sync(0xffffffffu, v);
#else
    v = max(v, __shfl_xor_sync(0xffffffffu, v, 16));
    v = max(v, __shfl_xor_sync(0xffffffffu, v, 8));
    v = max(v, __shfl_xor_sync(0xffffffffu, v, 4));
    v = max(v, __shfl_xor_sync(0xffffffffu, v, 2));
    v = max(v, __shfl_xor_sync(0xffffffffu, v, 1));
#endif
    return __uint_as_float(v);
#else
    return x;
#endif
"""
)
def warp_max_nonnegative(x: float) -> float:
    """Largest x >= 0 over the 32 lanes of the warp, to every lane: non-negative floats order like their
    bits as unsigned ints, so one integer reduction instruction does it on sm_80 and later."""
    ...


@wp.func_native(_butterfly_int_snippet("min"))
def warp_min_int(x: int) -> int:
    """Smallest x over the 32 lanes of the warp, returned to every lane."""
    ...


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
    return 32;
#else
    return 1;
#endif
"""
)
def warp_width() -> int:
    """Lanes per warp: 32 on CUDA, 1 on the CPU (where a block is one thread)."""
    ...


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
    return (int)__ballot_sync(0xffffffffu, flag);
#else
    return flag ? 1 : 0;
#endif
"""
)
def warp_ballot(flag: int) -> int:
    """Bit i set where lane i's flag is non-zero (the 32 bits of the result as an int; bit 31 makes it
    negative). Every lane of the warp must call it."""
    ...


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
    return __ffs(mask) - 1;
#else
    return mask == 0 ? -1 : __builtin_ctz((unsigned)mask);
#endif
"""
)
def lowest_set_bit(mask: int) -> int:
    """Index of the lowest set bit of mask (-1 for 0)."""
    ...


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
    return 31 - __clz(mask);
#else
    return mask == 0 ? -1 : 31 - __builtin_clz((unsigned)mask);
#endif
"""
)
def highest_set_bit(mask: int) -> int:
    """Index of the highest set bit of mask (-1 for 0)."""
    ...


@wp.func_native(
    """
    return (int)((unsigned)mask & ~(1u << (unsigned)bit));
"""
)
def clear_bit(mask: int, bit: int) -> int:
    """mask with bit `bit` (0-31) cleared, in unsigned arithmetic (no signed overflow at bit 31)."""
    ...


def _bit_cast_snippet(source: str, target_type: str, cuda_intrinsic: str) -> str:
    """Native body reinterpreting the 32 bits of argument `source` as a `target_type`: CUDA's intrinsic,
    memcpy on the CPU (the one cast C++ defines)."""
    return f"""
#if defined(__CUDA_ARCH__)
    return {cuda_intrinsic}({source});
#else
    {target_type} out;
    memcpy(&out, &{source}, sizeof(out));
    return out;
#endif
"""


@wp.func_native(_bit_cast_snippet("i", "float", "__int_as_float"))
def int_bits_as_float(i: int) -> float:
    """The float whose bit pattern is the int i: an int carried in a float slot of a record. Only ever
    copied, never computed with (arithmetic could flush or quiet the pattern)."""
    ...


@wp.func_native(_bit_cast_snippet("f", "int", "__float_as_int"))
def float_bits_as_int(f: float) -> int:
    """The inverse of int_bits_as_float."""
    ...


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
    return __syncthreads_or(flag) ? 1 : 0;
#else
    return flag;
#endif
"""
)
def block_any(flag: int) -> int:
    """1 if flag is non-zero in any thread of the block: one barrier with a predicate reduction. Every
    thread of the block must call it (on the CPU a block is one thread)."""
    ...


@wp.func_native(
    """
#if defined(__CUDA_ARCH__)
    return __expf(x);
#else
    return expf(x);
#endif
"""
)
def fast_exp(x: float) -> float:
    """exp(x) through the GPU's special-function unit (a few ulp, as gsplat's __expf); exact expf on CPU."""
    ...


def transposed_sum_plan(num_values: int) -> tuple[list[tuple[int, int, int]], list[int], int]:
    """The shuffle steps of a transposed warp sum of `num_values` values (see transposed_sum_snippet).

    Returns (halvings, pair_sums, held): each halving is (lane offset, sums kept, sums before padding):
    a lane whose offset bit is clear keeps the first `kept` of its running sums and sends the rest, a lane
    whose bit is set keeps the rest (zero-padded to an even count) and sends the first; pair_sums are the
    offsets of the steps left once a lane holds a single sum, added whole; held is how many sums each
    lane ends with (1 up to 32 values).
    """
    held = num_values
    halvings, pair_sums = [], []
    for offset in (16, 8, 4, 2, 1):
        if held == 1:
            pair_sums.append(offset)
            continue
        kept = (held + 1) // 2
        halvings.append((offset, kept, held))
        held = kept
    return halvings, pair_sums, held


def transposed_sum_column(lane: int, slot: int, halvings: list[tuple[int, int, int]]) -> int | None:
    """Which value's warp-wide sum `lane` holds in its `slot`-th sum after the halvings, or None for a
    sum of padding. (Python mirror of the index arithmetic in the snippet, for tests.)"""
    column = slot
    for offset, kept, count in reversed(halvings):
        column += kept if lane & offset else 0
        if column >= count:
            return None
    return column


def transposed_sum_snippet(values: list[str], out: str, row: str) -> str:
    """CUDA/C++ that adds the warp-wide sums of `values` (C expressions, one per column) to row `row` of
    the 2D float array `out`, for a native function whose arguments carry those names.

    On CUDA this is a transposed butterfly: at each of the five shuffle steps a lane keeps half of its
    running sums and trades the other half with its partner, so K values cost about K + 5 shuffles
    instead of 5 K, and the K totals end on K different lanes, which add them with one atomic
    instruction to K adjacent addresses (one row) instead of K atomics from lane 0. On the CPU a warp is
    one lane: the values are added as they are. Every lane of the warp must call it, with the same row.
    """
    halvings, pair_sums, held = transposed_sum_plan(len(values))
    lines = ["#if defined(__CUDA_ARCH__)", "const unsigned lane = threadIdx.x & 31u;"]
    lines += [f"float v{i} = {expr};" for i, expr in enumerate(values)]
    for offset, kept, count in halvings:
        if count % 2:  # an odd count is padded with a zero sum (a fresh variable only past the inputs)
            lines.append(f"{'float ' if count >= len(values) else ''}v{count} = 0.0f;")
        lines.append(f"{{ const bool up = (lane & {offset}u) != 0u;")
        lines += [f"  const float send{i} = up ? v{i} : v{i + kept}; const float keep{i} = up ? v{i + kept} : v{i};"
                  for i in range(kept)]
        lines += [f"  v{i} = keep{i} + __shfl_xor_sync(0xffffffffu, send{i}, {offset});" for i in range(kept)]
        lines.append("}")
    lines += [f"v0 += __shfl_xor_sync(0xffffffffu, v0, {offset});" for offset in pair_sums]
    # Lanes that summed whole pairs hold the same total: the one with the offset bit clear adds it.
    owner = " && ".join(f"(lane & {offset}u) == 0u" for offset in pair_sums) or "true"
    lines.append(f"if ({owner}) {{")
    for slot in range(held):
        lines.append(f"  {{ int col = {slot}; bool real = true;")
        for offset, kept, count in reversed(halvings):
            lines.append(f"    col += (lane & {offset}u) ? {kept} : 0; real = real && col < {count};")
        lines.append(f"    if (real) atomicAdd(wp::address({out}, {row}, col), v{slot}); }}")
    lines.append("}")
    lines.append("#else")
    lines += [f"*wp::address({out}, {row}, {i}) += {expr};" for i, expr in enumerate(values)]
    lines.append("#endif")
    return "\n".join(lines) + "\n"  # Warp closes the function right after the snippet
