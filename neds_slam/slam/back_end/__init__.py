"""The back end: mapping over a window of keyframes (`mapping`), the window's poses optimised with it
(`window_poses`), keyframe selection on a clock or by covisibility (`keyframes`), and loop closure
(`loop_closure`: detection, verification, moving the map) with its keyframe pose graph (`pose_graph`)."""
