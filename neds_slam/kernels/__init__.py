"""neds_slam's own Warp kernels: fused steps of its loops (losses, the map's optimiser), no torch here."""
