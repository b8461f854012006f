"""Channel vectors: colors and features are composited together as one vector of C channels."""

import functools

import warp as wp


@functools.cache
def channel_vector(num_channels: int):
    """The Warp vector type holding `num_channels` float32 channels (colors first, then features)."""
    return wp.types.vector(length=num_channels, dtype=wp.float32)
