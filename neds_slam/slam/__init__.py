"""The SLAM algorithm, without the plumbing of a run.

- `front_end/`: tracking a frame against the map (photometric refinement, ICP's geometric start, image
  pyramids).
- `map/`: the Gaussian map and what changes it: densification, pruning rules, virtual-view pruning (VCVP),
  the per-row Adam.
- `back_end/`: mapping (optimising the map over a window of keyframes) and keyframe selection; the window's
  pose optimisation and loop closure go here.
- `view.py` (one frame as mapping sees it), `losses.py` and `fused.py` (the objectives and their fused Warp
  forms) are shared by the three.

`map` imports nothing of `front_end` or `back_end`, and those two import nothing of each other.
"""
