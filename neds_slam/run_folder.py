"""The run folder: its file names and atomic writes (temporary file in the same folder, then os.replace).

Every file a run writes goes through these helpers, so a run killed at any moment leaves each file either
at its previous complete version or at its new complete version, never half-written.
"""

from __future__ import annotations

import io
import json
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
import yaml

from neds_slam.errors import RunFolderError, brief, yaml_error_text
from neds_slam.safe_yaml import load_yaml
from neds_slam.text_files import TextFileError, read_text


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
        return (self.config, self.intrinsics, self.trajectory_est, self.trajectory_gt, self.map, self.semantics,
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
            metrics = json.loads(read_text(self.metrics))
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

        Raises:
            RunFolderError: naming the folder (or its config.yaml), what is there and the flag that allows it.
        """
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
            differences = config_differences(read_text(self.config), config_yaml)
        except (yaml.YAMLError, TextFileError) as error:
            reason = yaml_error_text(error) if isinstance(error, yaml.YAMLError) else error.problem
            raise RunFolderError(f"{self.config}: not a readable run config ({reason}); "
                                 "pass --overwrite to replace the run, or choose another --out") from None
        if differences:
            shown = "; ".join(differences[:4]) + ("; ..." if len(differences) > 4 else "")
            raise RunFolderError(f"{self.config}: the run here was made with a different config ({shown}); "
                                 "resume with the same --config/--frames/--downscale, or pass --overwrite to replace it")
        return FolderState(checkpoint=self.checkpoint.is_file(), complete=complete)


def describe_entries(entries: list[str]) -> str:
    """'3 entries: a, b, c' (the first three names of a folder listing, then '...')."""
    shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
    return f"{len(entries)} entries: {shown}"


def folder_entries(folder: Path) -> list[str]:
    """The sorted names in `folder` ([] when it is missing)."""
    return sorted(p.name for p in Path(folder).iterdir()) if Path(folder).is_dir() else []


@dataclass(frozen=True)
class FolderState:
    """What `RunFolder.prepare` found: a checkpoint to resume from, whether the run there completed, and
    whether a previous run is to be replaced (`remove_previous_run` before writing)."""

    checkpoint: bool
    complete: bool
    replaces_run: bool = False


#: Config keys that change no result (display, start-up and bookkeeping): a resume may differ in them.
NON_RESULT_KEYS = ("run.progress", "run.warmup", "run.check_frames", "run.checkpoint_every_keyframes")


def config_differences(saved_yaml: str, new_yaml: str) -> list[str]:
    """The dotted keys whose values differ between two resolved configs, as 'key: saved -> new', ignoring
    `NON_RESULT_KEYS`."""
    def flat(tree: Any, prefix: str = "") -> dict[str, Any]:
        if not isinstance(tree, dict):
            return {prefix: tree}
        out: dict[str, Any] = {}
        for key, value in tree.items():
            out.update(flat(value, f"{prefix}.{key}" if prefix else str(key)))
        return out

    saved, new = flat(load_yaml(saved_yaml) or {}), flat(load_yaml(new_yaml) or {})
    keys = sorted((set(saved) | set(new)) - set(NON_RESULT_KEYS))
    return [f"{key}: {saved.get(key)!r} -> {new.get(key)!r}" for key in keys if saved.get(key) != new.get(key)]


def atomic_write(path: str | os.PathLike, write: Callable[[io.BufferedWriter], None]) -> Path:
    """Call `write(file)` on a temporary file next to `path`, fsync it, then rename it onto `path`.

    Args:
        path: destination file; its folder must exist.
        write: writes the whole content to the binary file object it is given.

    Returns:
        `path` as a Path.
    """
    path = Path(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        # mkstemp makes the file 0600; the result is an ordinary output and gets the user's umask.
        os.fchmod(fd, 0o666 & ~current_umask())
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, path)
    except BaseException as error:
        if os.path.exists(tmp_name):
            os.unlink(tmp_name)
        if isinstance(error, OSError) and error.filename is None:
            # A failed write (a full disk) names no file; the one-line error must say which.
            raise OSError(error.errno, error.strerror or str(error), str(path)) from error
        raise
    return path


def current_umask() -> int:
    """The process's file-creation mask (read by setting it and restoring it at once)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Atomically write `data` to `path`."""
    return atomic_write(path, lambda f: f.write(data))


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Atomically write `text` (UTF-8) to `path`."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Atomically write `obj` as indented JSON (NaN/inf become null, since JSON has neither)."""
    return write_text(path, json.dumps(_json_safe(obj), indent=2, sort_keys=False) + "\n")


def torch_save(path: str | os.PathLike, obj: Any) -> Path:
    """Atomically `torch.save` `obj` to `path`.

    Serialised in memory first: torch.save writing to a file that hits a full disk raises a RuntimeError
    ("file write failed") that names no file and no reason; a plain write raises OSError(ENOSPC).
    """
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return write_bytes(path, buffer.getbuffer())


def torch_load_problem(error: BaseException) -> str:
    """What torch.load's error says is wrong with the file, in a few words (its own text runs to a dozen
    lines of advice to pass weights_only=False, which is not advice to give about a file nobody trusts)."""
    text = str(error)
    found = re.search(r"Unsupported global: (?:GLOBAL )?(\S+)", text)
    if "Weights only load failed" in text and found:
        return f"it holds Python objects, not only tensors (a {found.group(1)}): not a file neds-slam wrote"
    if "Weights only load failed" in text or "PytorchStreamReader" in text or isinstance(error, (KeyError, EOFError)) or "pickle" in type(error).__module__:
        return "not a torch file, or one cut short"
    first = next((line.strip() for line in text.splitlines() if line.strip()), type(error).__name__)
    return first.split(". ")[0][:120]


def save_figure(path: str | os.PathLike, figure) -> Path:
    """Atomically save a matplotlib figure as PNG."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    return write_bytes(path, buffer.getvalue())


def write_intrinsics(path: str | os.PathLike, K: np.ndarray, width: int, height: int) -> Path:
    """Write `intrinsics.json` = {width, height, fx, fy, cx, cy} of the camera the map is rendered with.

    Args:
        K: [3, 3] pinhole intrinsics in pixels.
        width, height: image size in pixels.
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"K: expected shape [3, 3], got {list(K.shape)}")
    return write_json(path, {"width": int(width), "height": int(height), "fx": float(K[0, 0]),
                             "fy": float(K[1, 1]), "cx": float(K[0, 2]), "cy": float(K[1, 2])})


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        return value if np.isfinite(value) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return _json_safe(obj.tolist())
    return obj
