"""The SLAM algorithm, without the plumbing of a run.

- `front_end/`: tracking a frame against the map (photometric refinement, ICP's geometric start, image
  pyramids).
- `map/`: the Gaussian map and what changes it: densification, pruning rules, virtual-view pruning (VCVP),
  the per-row Adam.
- `back_end/`: mapping (optimising the map over a window of keyframes, with the window's poses when asked),
  keyframe selection (on a clock or by covisibility), loop closure and its pose graph.
- `view.py` (one frame as mapping sees it), `losses.py` and `fused.py` (the objectives and their fused Warp
  forms) and `depth_icp.py` (ICP of depth images) are shared by the three.

`map` imports nothing of `front_end` or `back_end`, and those two import nothing of each other.
"""
