"""The life of a run: the loop over frames (`pipeline`), the real-time two-thread mode (`concurrent`), the
warm-up, checkpoints, the run folder, the final report and its plots, and opening a dataset folder for a
run (`sequence`).

`neds_slam.run.run(dataset, config, out_dir)` runs the whole SLAM on a dataset, as `neds-slam run` does;
`neds_slam.run.Slam` processes one frame at a time. Both are imported on first use, so that reading a run
folder does not load the renderer.
"""

from __future__ import annotations

__all__ = ["Slam", "run"]


def __getattr__(name: str):
    if name in __all__:
        from neds_slam.run import pipeline

        return getattr(pipeline, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
