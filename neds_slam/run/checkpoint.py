"""Checkpoints of a running SLAM session: written atomically, read back by `--resume`.

A checkpoint holds everything the run loop needs to continue as if it had never stopped: the map with its
Adam state, the trajectory so far (which is also the motion model's state), the keyframes' indices and
poses (their images are re-read from the dataset), the random streams, the timers, the divergence log and
the resolved config it was written under.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from neds_slam.common import files
from neds_slam.common.errors import UserError
from neds_slam.run.folder import NON_RESULT_KEYS, REPORT_KEYS, config_differences

FORMAT_VERSION = 1


class CheckpointError(UserError, RuntimeError):
    """A checkpoint that cannot be resumed from (wrong version, or written under another config)."""


def save_checkpoint(path: str | os.PathLike, state: dict[str, Any]) -> Path:
    """Write `state` (CPU tensors and plain values) to `path` atomically."""
    return files.torch_save(path, {"format_version": FORMAT_VERSION, **state})


def load_checkpoint(path: str | os.PathLike, *, expected_config_yaml: str | None = None,
                    expected_dataset: dict | None = None) -> dict[str, Any] | None:
    """The state saved at `path`, or None when there is no checkpoint.

    Args:
        path: the checkpoint file.
        expected_config_yaml: when given, the resolved config the run is resumed under; a checkpoint written
            under a different one is refused (continuing it would mix two experiments), but for
            `NON_RESULT_KEYS` and `REPORT_KEYS` (the report is made after the loop).
        expected_dataset: when given, the identity of the sequence being resumed (see `dataset_identity`);
            a checkpoint of another sequence is refused.

    Raises:
        CheckpointError: unknown format version or a different config.
    """
    path = Path(path)
    if not path.is_file():
        return None
    try:
        # weights_only=False: the state holds the random streams' states; the file is the run's own.
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as error:  # torch.load raises many kinds for a file cut short or not a checkpoint
        raise CheckpointError(f"{path}: not a readable checkpoint ({files.torch_load_problem(error)}); move it "
                              "away to resume from frame 0, or pass --overwrite to start the run again") from None
    if not isinstance(state, dict):
        raise CheckpointError(f"{path}: not a checkpoint (it holds a {type(state).__name__}); move it away to "
                              "resume from frame 0, or pass --overwrite to start the run again")
    if state.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{path}: unsupported checkpoint format {state.get('format_version')!r}")
    differences = [] if expected_config_yaml is None else config_differences(
        state.get("config_yaml") or "", expected_config_yaml, ignore=NON_RESULT_KEYS + REPORT_KEYS)
    if differences:
        raise CheckpointError(f"{path}: written under a different config than this run's ({'; '.join(differences[:4])}); "
                              "resume with the same --config/--frames/--downscale, or start a new --out folder")
    saved = state.get("dataset")
    if expected_dataset is not None and saved is not None and saved != expected_dataset:
        raise CheckpointError(f"{path}: written for another sequence ({saved}) than this run's ({expected_dataset}); "
                              "resume with the same --data, or start a new --out folder")
    return state


def dataset_identity(dataset) -> dict[str, Any]:
    """What names the sequence a checkpoint belongs to: its folder, frame count and image size."""
    return {"root": str(Path(dataset.root).resolve()), "frames": len(dataset),
            "size": [int(dataset.width), int(dataset.height)]}
