"""A run folder's map, semantics and trajectories read for exporting, rendering and viewing: the map as
splats (map.pt or a PLY), the decoder's classes per Gaussian, the world's up axis and the TUM trajectories.

Every problem is an ExportError naming the file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from neds_slam.common.errors import brief
from neds_slam.common.files import torch_load_problem
from neds_slam.export.usd import WorldUp
from neds_slam.export.errors import ExportError
from neds_slam.export.ply import read_ply
from neds_slam.export.splats import GaussianSplats

MAP_FILE = "map.pt"
SEMANTICS_FILE = "semantics.pt"
INTRINSICS_FILE = "intrinsics.json"
TRAJECTORY_FILES = {"est": "trajectory_est.txt", "gt": "trajectory_gt.txt"}


def load_splats(run_dir: Path | None, map_path: Path | None, device: str = "cpu", *,
                purpose: str = "export") -> GaussianSplats:
    """The map to export, render or view: `map_path` (.ply read as splats, anything else as a GaussianMap
    checkpoint) when given, else RUN_DIR/map.pt; checked by `check_map` (every command reads it here).

    Args:
        purpose: what the command does with the map ("export", "render", "show"), for the message of an
            empty map.
    """
    if map_path is None:
        if run_dir is None:
            raise ExportError("no map: give RUN_DIR or --map")
        if Path(run_dir).is_file():
            raise ExportError(f"{run_dir}: is a file, not a run folder; give a run folder, or the map with --map")
        map_path = run_dir / MAP_FILE
    map_path = Path(map_path)
    if map_path.suffix.lower() == ".ply":
        return check_map(read_ply(map_path, device=device), map_path, purpose)  # read_ply refuses non-finite values
    if not map_path.is_file():
        raise ExportError(f"{map_path}: no such map file")
    from neds_slam.slam.map.gaussian_map import GaussianMap

    try:
        state = torch.load(map_path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch.load raises many kinds; name the file either way
        raise ExportError(f"{map_path}: cannot load the map: {torch_load_problem(error)}") from None
    try:
        splats = GaussianSplats.from_map(GaussianMap.from_state_dict(state, device))
    except AttributeError:  # not even a mapping of tensors (a list, a number): nothing to name
        raise ExportError(f"{map_path}: not a map neds-slam wrote (expected its dict of tensors)") from None
    except KeyError as error:
        raise ExportError(f"{map_path}: not a map neds-slam wrote (no {brief(error.args[0])} entry)") from None
    except (ValueError, TypeError) as error:  # from_state_dict names the tensor and its shape
        raise ExportError(f"{map_path}: not a map neds-slam wrote, or a damaged one: {_cut(error)}") from None
    return check_map(splats, map_path, purpose)


def check_map(splats: GaussianSplats, map_path: Path, purpose: str = "export") -> GaussianSplats:
    """`splats` when they can be used; the one check of a loaded map that `export`, `render` and `view` share.

    Raises:
        ExportError: naming `map_path`: the map has no Gaussians (a run whose map emptied), or a NaN or
            infinite value, a scale that overflows included (a NaN Gaussian turns every pixel it touches
            NaN, and a render black, silently; export refused an infinite scale that render drew).
    """
    if splats.num_gaussians == 0:
        raise ExportError(f"{map_path}: the map has no Gaussians; nothing to {purpose}")
    bad = splats.first_non_finite()
    if bad is None and not bool(torch.isfinite(splats.scales).all()):  # a log scale past 88: inf in float32
        bad = ("scales", int(torch.nonzero(~torch.isfinite(splats.scales).all(dim=1))[0, 0]))
    if bad is not None:
        raise ExportError(f"{map_path}: {bad[0]} is not finite at Gaussian {bad[1]} of {splats.num_gaussians}; "
                          "the map is damaged (a diverged run?)")
    return splats


def _cut(error: Exception, limit: int = 200) -> str:
    """An exception's text on one line, cut to `limit` characters."""
    text = " ".join(str(error).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def load_semantics(run_dir: Path | None, device: str = "cpu"):
    """RUN_DIR/semantics.pt (the decoder and class names) as a SavedSemantics, or None without one."""
    if run_dir is None or not (Path(run_dir) / SEMANTICS_FILE).is_file():
        return None
    from neds_slam.semantics.fusion import SavedSemantics

    path = Path(run_dir) / SEMANTICS_FILE
    try:
        torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch.load raises many kinds; name the file either way
        raise ExportError(f"{path}: cannot load the semantics: {torch_load_problem(error)}") from None
    try:  # a torch file; what it holds may still not be semantics (another file renamed, a damaged one)
        return SavedSemantics.load(path, device)
    except KeyError as error:
        raise ExportError(f"{path}: not a semantics file neds-slam wrote (no {brief(error.args[0])} entry)") from None
    except AttributeError:  # not even a dict (a list, a number): nothing to name
        raise ExportError(f"{path}: not a semantics file neds-slam wrote (expected its dict)") from None
    except (ValueError, TypeError, RuntimeError) as error:  # RuntimeError: decoder weights of other shapes
        raise ExportError(f"{path}: not a semantics file neds-slam wrote, or a damaged one: {_cut(error)}") from None


def with_semantic_classes(splats: GaussianSplats, run_dir: Path | None) -> GaussianSplats:
    """The splats with each Gaussian's class (its code decoded by the run's decoder) as `labels`, when the
    run has semantics.pt and the map carries its codes; the splats as they are otherwise."""
    saved = load_semantics(run_dir, str(splats.device))
    if saved is None or splats.features is None:  # the decoder's classes win over labels kept per Gaussian
        return splats
    check_semantics_match(saved, splats, run_dir)
    from dataclasses import replace

    return replace(splats, labels=saved.decode(splats.features).to(torch.int64))


def check_semantics_match(saved, splats: GaussianSplats, run_dir: Path | None, map_path: Path | None = None) -> None:
    """Refuse a semantics.pt that cannot decode this map's codes (another run's, or a map given with --map).

    Raises:
        ExportError: naming RUN_DIR/semantics.pt (and the map): the map has no codes, or codes of another size.
    """
    where = Path(run_dir) / SEMANTICS_FILE if run_dir is not None else Path(SEMANTICS_FILE)
    if map_path is not None:
        the_map = Path(map_path)
    else:
        the_map = Path(run_dir) / MAP_FILE if run_dir is not None else "the map"
    if splats.features is None:
        raise ExportError(f"{where}: {the_map} holds no semantic codes to decode (a map without features)")
    if splats.features.shape[1] != saved.gaussian_dim:
        raise ExportError(f"{where}: decodes {saved.gaussian_dim}-d codes, but {the_map} has "
                          f"{splats.features.shape[1]} feature channels; it is not this map's semantics")


def resolve_world_up(choice: str, run_dir: Path | None, trajectory: np.ndarray | None) -> WorldUp:
    """`choice` as a WorldUp; "auto" guesses it from `trajectory`, else from RUN_DIR's estimated trajectory,
    else takes -y (an OpenCV-style world such as the first camera's frame)."""
    if choice != "auto":
        return WorldUp(choice)
    if trajectory is None and run_dir is not None and (run_dir / TRAJECTORY_FILES["est"]).is_file():
        trajectory = load_trajectory(run_dir, "est", allow_empty=True)[1]
    if trajectory is None or len(trajectory) == 0:
        return WorldUp.NEG_Y
    return WorldUp.from_trajectory(trajectory)


def load_trajectory(run_dir: Path, which: str, *, allow_empty: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps [F] s, world_from_camera [F, 4, 4] OpenCV axes) of RUN_DIR's `est` or `gt` trajectory.

    Raises:
        ExportError: naming the file: missing, unreadable, or (unless `allow_empty`) holding no poses, which
            rendered "0 views" with exit 0 and exported a camera without frames.
    """
    from neds_slam.evaluation.trajectory_io import read_tum

    path = run_dir / TRAJECTORY_FILES[which]
    if not path.is_file():
        raise ExportError(f"{path}: no such trajectory file")
    try:
        timestamps, world_from_camera = read_tum(path)
    except ValueError as error:  # a DatasetError names the file itself
        raise ExportError(f"{path}: {getattr(error, 'problem', error)}") from None
    if len(timestamps) == 0 and not allow_empty:
        raise ExportError(f"{path}: holds no poses (an empty trajectory); render --trajectory orbit and "
                          "export --trajectory none do without one")
    return np.asarray(timestamps, np.float64), np.asarray(world_from_camera, np.float64).reshape(-1, 4, 4)
