"""Warp kernels of the renderer. Only @wp.func / @wp.kernel / @wp.struct live here; no torch."""
