"""The compositing record: what compositing reads of one (camera, Gaussian), in one 32-byte vector.

Its own module so that projection (which writes one per Gaussian) and the gather (which copies them into
tile order) can both use it without importing each other.
"""

import warp as wp

SplatRecord = wp.types.vector(length=8, dtype=wp.float32)
"""(mean x, mean y, conic a, conic b, conic c, opacity, depth, id): 32 bytes, one aligned load. The id is
the (camera, Gaussian) row C*n + g as int bits (warp_reduce.int_bits_as_float; read back with
float_bits_as_int), so compositing finds a record's gradient row without a second, dependent load."""
RECORD_ID = wp.constant(7)
