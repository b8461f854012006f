"""A run over a dataset folder: open it with the config's dataset section, then run the pipeline into a run
folder (what `neds-slam run`, the example and each ablation row do)."""

from __future__ import annotations

from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any, Callable

import torch

from neds_slam import datasets
from neds_slam.configs import SlamConfig
from neds_slam.common.locks import FolderLock

#: Makes the observer a run reports to, given the opened dataset and the run folder; a context manager, so
#: that what it opened (a viewer's server) is closed however the run ends.
ObserverFactory = Callable[[Any, Path], AbstractContextManager]


def run_sequence(data: Path, config: SlamConfig, out: Path | None, device: torch.device, resume: bool,
                 overwrite: bool = False, *, observe: ObserverFactory | None = None) -> dict:
    """Open the dataset at `data` and run the pipeline into `out` (default runs/<dataset name>).

    Args:
        observe: when given, `observe(dataset, out)` is entered around the run and the observer it yields
            receives the loop's updates (the live viewer).

    Returns:
        The run's metrics (metrics.json's content).
    """
    from neds_slam.run import pipeline  # the renderer is only imported when a run starts

    dataset = datasets.open(data, config.dataset)
    out = out or Path("runs") / dataset.name
    print(f"neds-slam: {dataset.name} ({len(dataset)} frames, {dataset.width}x{dataset.height}), config "
          f"{config.name!r}, device {device}, run folder {out}")
    if observe is None:
        return pipeline.run(dataset, config, out, device=device, resume=resume, overwrite=overwrite)
    # Locked before the viewer starts: a second writer is refused before it opens a port (run locks again).
    with FolderLock(out, "run"), observe(dataset, out) as observer:
        return pipeline.run(dataset, config, out, device=device, resume=resume, overwrite=overwrite,
                            observer=observer)
