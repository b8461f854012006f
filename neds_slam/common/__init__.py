"""What every layer of neds_slam may use and that knows nothing of SLAM: errors, safe file writes and the
output-folder rules, YAML and text reading, value ranges, timers, interrupts and rigid-transform math.

It imports nothing of neds_slam outside itself (tests/neds_slam/test_layers.py checks it).
"""
