"""The front end: each frame's pose against the map (tracking, ICP's geometric start, image pyramids)."""
