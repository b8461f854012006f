"""The run folder: its file names, what a new, resumed or replaced run finds there, and whether a resumed
run's config matches the saved one. Its files are written by neds_slam.common.files (whole or not at all)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from neds_slam.common.errors import RunFolderError, brief, yaml_error_text
from neds_slam.common.safe_yaml import load_yaml
from neds_slam.common.text_files import TextFileError, read_text
# The file helpers lived here before neds_slam.common.files; `run_folder.write_json` and the like keep working.
from neds_slam.common.files import (  # noqa: F401
    atomic_write, current_umask, describe_entries, folder_entries, save_figure, torch_load_problem, torch_save,
    write_bytes, write_intrinsics, write_json, write_text)
from neds_slam.common.text_files import parse_json


@dataclass(frozen=True)
class RunFolder:
    """Paths of the files in one run folder (`root`)."""

    root: Path

    @property
    def config(self) -> Path:
        return self.root / "config.yaml"

    @property
    def intrinsics(self) -> Path:
        return self.root / "intrinsics.json"

    @property
    def trajectory_est(self) -> Path:
        return self.root / "trajectory_est.txt"

    @property
    def trajectory_gt(self) -> Path:
        return self.root / "trajectory_gt.txt"

    @property
    def trajectory_keyframes(self) -> Path:
        """The keyframes' estimated poses (TUM format): which entries of trajectory_est.txt are keyframes."""
        return self.root / "trajectory_keyframes.txt"

    @property
    def map(self) -> Path:
        return self.root / "map.pt"

    @property
    def semantics(self) -> Path:
        """The decoder's weights and the class names (neds_slam.semantics.SavedSemantics)."""
        return self.root / "semantics.pt"

    @property
    def metrics(self) -> Path:
        return self.root / "metrics.json"

    @property
    def checkpoint(self) -> Path:
        return self.root / "checkpoint.pt"

    @property
    def trajectory_plot(self) -> Path:
        return self.root / "trajectory.png"

    @property
    def error_plot(self) -> Path:
        return self.root / "ate_per_frame.png"

    @property
    def render_grid(self) -> Path:
        return self.root / "renders.png"

    @property
    def timings(self) -> Path:
        return self.root / "timings.csv"

    @property
    def log(self) -> Path:
        return self.root / "log.txt"

    def create(self) -> "RunFolder":
        """Make the folder (and parents) if missing; returns self."""
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise RunFolderError(f"{self.root}: exists and is not a folder; choose another --out") from None
        return self

    def output_files(self) -> tuple[Path, ...]:
        """Every file a run writes here (the checkpoint included)."""
        return (self.config, self.intrinsics, self.trajectory_est, self.trajectory_gt, self.trajectory_keyframes,
                self.map, self.semantics,
                self.metrics, self.checkpoint, self.trajectory_plot, self.error_plot, self.render_grid, self.timings,
                self.log)

    def is_run_folder(self) -> bool:
        """Whether a run was started here: its config.yaml and intrinsics.json, both written before the first
        frame (a config.yaml alone is a common file name)."""
        return self.config.is_file() and self.intrinsics.is_file()

    def read_metrics(self) -> dict:
        """The completed run's metrics.json.

        Raises:
            RunFolderError: it is not a readable JSON object (edited, or cut short by a full disk).
        """
        try:
            metrics = parse_json(read_text(self.metrics))
        except ValueError as error:  # JSONDecodeError and TextFileError alike
            metrics = getattr(error, "problem", str(error))
        if not isinstance(metrics, dict):
            raise RunFolderError(f"{self.metrics}: not a readable metrics file ({brief(metrics)}); "
                                 "--overwrite runs it again, or choose another --out")
        return metrics

    def remove_previous_run(self) -> None:
        """Delete a previous run's files (`output_files`), keeping anything else in the folder."""
        for path in self.output_files():
            path.unlink(missing_ok=True)

    def prepare(self, config_yaml: str, *, resume: bool, overwrite: bool) -> "FolderState":
        """Check that a run with `config_yaml` may write here, and say what it finds; nothing is changed (a
        previous run that `overwrite` replaces is removed by the caller, `remove_previous_run`, once every
        other check has passed).

        - A missing or empty folder is always fine.
        - A non-empty folder that is not a run folder is refused unless `overwrite` (then same-name files
          are replaced, others kept).
        - A run folder is refused without `resume` or `overwrite`. With `resume` its config must match
          `config_yaml` (up to `NON_RESULT_KEYS`), whether or not a checkpoint exists. With `overwrite`
          the state says to remove the previous run's files first, so nothing of it can mix into the new one.

        - `resume` and `overwrite` together are refused: one continues the run, the other replaces it.
        - A resume from a checkpoint may differ in `REPORT_KEYS` too (the report is made after the loop:
          a run that failed in its report is resumed into it with a corrected value).

        Raises:
            RunFolderError: naming the folder (or its config.yaml), what is there and the flag that allows it.
        """
        if resume and overwrite:
            raise RunFolderError("--resume and --overwrite: choose one (--resume continues the run in "
                                 f"{self.root}, --overwrite replaces it)")
        if self.root.exists() and not self.root.is_dir():
            raise RunFolderError(f"{self.root}: exists and is not a folder; choose another --out")
        entries = folder_entries(self.root)
        if not entries:
            return FolderState(checkpoint=False, complete=False)
        if not self.is_run_folder():
            if overwrite:
                return FolderState(checkpoint=False, complete=False)
            raise RunFolderError(f"{self.root}: not empty and not a run folder ({describe_entries(entries)}); "
                                 "choose another --out, or pass --overwrite to write a run into it")
        complete = self.metrics.is_file()
        if overwrite:
            return FolderState(checkpoint=False, complete=False, replaces_run=True)
        if not resume:
            what = "a completed run" if complete else "an unfinished run" + (" with a checkpoint" if self.checkpoint.is_file() else "")
            raise RunFolderError(f"{self.root}: holds {what}; --resume {'reuses' if complete else 'continues'} it, "
                                 "--overwrite replaces it, or choose another --out")
        try:
            ignored = NON_RESULT_KEYS + (REPORT_KEYS if self.checkpoint.is_file() else ())
            differences = config_differences(read_text(self.config), config_yaml, ignore=ignored)
        except (yaml.YAMLError, TextFileError) as error:
            reason = yaml_error_text(error) if isinstance(error, yaml.YAMLError) else error.problem
            raise RunFolderError(f"{self.config}: not a readable run config ({reason}); "
                                 "pass --overwrite to replace the run, or choose another --out") from None
        if differences:
            shown = "; ".join(differences[:4]) + ("; ..." if len(differences) > 4 else "")
            raise RunFolderError(f"{self.config}: the run here was made with a different config ({shown}); "
                                 "resume with the same --config/--frames/--downscale, or pass --overwrite to replace it")
        return FolderState(checkpoint=self.checkpoint.is_file(), complete=complete)


@dataclass(frozen=True)
class FolderState:
    """What `RunFolder.prepare` found: a checkpoint to resume from, whether the run there completed, and
    whether a previous run is to be replaced (`remove_previous_run` before writing)."""

    checkpoint: bool
    complete: bool
    replaces_run: bool = False


#: Config keys that change no result (display, start-up and bookkeeping): a resume may differ in them.
NON_RESULT_KEYS = ("run.progress", "run.warmup", "run.check_frames", "run.checkpoint_every_keyframes")

#: Config keys that change only the report made after the SLAM loop: a resume from a checkpoint may
#: differ in them (a completed run's metrics were made under them, so its resume may not).
REPORT_KEYS = ("run.lpips_weights", "run.eval_stride", "run.grid_frames")


def config_differences(saved_yaml: str, new_yaml: str, *, ignore: tuple[str, ...] = NON_RESULT_KEYS) -> list[str]:
    """The dotted keys whose values differ between two resolved configs, as 'key: saved -> new', ignoring
    `ignore` (default `NON_RESULT_KEYS`)."""
    def flat(tree: Any, prefix: str = "") -> dict[str, Any]:
        if not isinstance(tree, dict):
            return {prefix: tree}
        out: dict[str, Any] = {}
        for key, value in tree.items():
            out.update(flat(value, f"{prefix}.{key}" if prefix else str(key)))
        return out

    saved, new = flat(load_yaml(saved_yaml) or {}), flat(load_yaml(new_yaml) or {})
    keys = sorted((set(saved) | set(new)) - set(ignore))
    return [f"{key}: {saved.get(key)!r} -> {new.get(key)!r}" for key in keys if saved.get(key) != new.get(key)]
