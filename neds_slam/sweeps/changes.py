"""A sweep started again after its spec changed: a configuration or dataset whose name stayed but whose
content did not. Its finished runs belong to the old content; summarising them as the new one's would be a
wrong result reported as success, so the sweep refuses before anything runs (docs/sweeps.md)."""

from __future__ import annotations

from pathlib import Path

import yaml

from neds_slam.configs import dump_yaml
from neds_slam.run.folder import RunFolder, config_differences
from neds_slam.sweeps.plan import SweepRun
from neds_slam.sweeps.spec import SpecError, SweepSpec
from neds_slam.common.text_files import read_text
from neds_slam.common.text_files import parse_json


def check_unchanged(spec: SweepSpec, runs: list[SweepRun]) -> None:
    """Raise a SpecError (naming the configuration's spec line) for the first run whose run folder was made
    with another config, or, completed, from another dataset folder. A folder whose config cannot be read
    is left to the run itself, which says so."""
    for run in runs:
        folder = RunFolder(run.folder)
        if not folder.is_run_folder():
            continue
        try:
            differences = config_differences(read_text(folder.config), dump_yaml(run.config))
        except (ValueError, yaml.YAMLError):  # not readable: the run itself reports it
            continue
        where = f"{spec.source}:{run.config_line}: configuration {run.config_name!r} on dataset {run.dataset.name!r}"
        if differences:
            shown = "; ".join(differences[:4]) + ("; ..." if len(differences) > 4 else "")
            raise SpecError(f"{where}: its run folder {run.folder} was made with another config ({shown}); give "
                            "the changed configuration a new name, or remove that run folder")
        saved_root = _completed_dataset_root(folder)
        if saved_root is not None and run.dataset.path is not None and saved_root != str(Path(run.dataset.path).resolve()):
            raise SpecError(f"{where}: its run folder {run.folder} holds a run of {saved_root}, not of "
                            f"{run.dataset.path}; give the changed dataset a new name, or remove that run folder")


def _completed_dataset_root(folder: RunFolder) -> str | None:
    """The dataset folder a completed run names in its metrics.json (None before it finished, or for a run
    written before metrics.json named it)."""
    try:
        saved = parse_json(read_text(folder.metrics)).get("dataset")
    except (OSError, ValueError, AttributeError):
        return None
    return saved.get("root") if isinstance(saved, dict) else None
