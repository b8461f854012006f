"""The back end: mapping over a window of keyframes (`mapping`) and keyframe selection (`keyframes`); the
window's pose optimisation, covisibility and loop closure belong here."""
