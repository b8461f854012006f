"""The synthetic room written as a folder that is whole or absent, and known by what it was made from.

`neds-slam synth DIR` used to write frame by frame into DIR: over an existing dataset it rewrote some frames
and left others, the dataset lost and inconsistent. Now the scene is written into a hidden folder beside
DIR and moved into place once complete, with `.neds-synth.json` (its arguments) in it. Asked again for the
same scene, DIR is left as it is; for another one, or into a folder that is not a scene, it is refused
unless `overwrite`. The sweep's synthetic datasets go through here too.
"""

from __future__ import annotations

import inspect
import shutil
from pathlib import Path

from neds_slam.common.errors import OutputError
from neds_slam.common.outputs import FolderClaim, install_folder, staging_folder

MARKER = ".neds-synth.json"
#: The file names a scene has, beside the marker (what `overwrite` removes of a previous scene's frames).
SCENE_FOLDERS = {"results": ("frame", "depth"), "semantic": ("semantic",), "instance": ("instance",)}
SCENE_FILES = ("traj.txt", "camera.yaml", "classes.json", "semantic_sim.json")


def scene_files(root: Path) -> list[Path]:
    """The files of `root` a synthetic scene writes (frames by their name patterns, and the others)."""
    files = [root / name for name in SCENE_FILES]
    for folder, prefixes in SCENE_FOLDERS.items():
        if (root / folder).is_dir():
            files += [p for p in (root / folder).iterdir() if p.name.startswith(prefixes) and p.stem[-6:].isdigit()]
    return files


def scene_arguments(**given) -> dict:
    """All of `write_synthetic_scene`'s arguments but the folder, `given` over its defaults, `kinect` as a
    bool (so that a spec naming a default and one leaving it out make the same scene)."""
    from neds_slam.datasets.synthetic import write_synthetic_scene

    defaults = {name: parameter.default for name, parameter in inspect.signature(write_synthetic_scene).parameters.items()
                if parameter.kind is inspect.Parameter.KEYWORD_ONLY}
    arguments = {**defaults, **given}
    arguments["kinect"] = bool(arguments["kinect"])
    return arguments


def make_scene_folder(out: Path, arguments: dict, *, overwrite: bool = False) -> bool:
    """Write the synthetic room with `arguments` (those of `write_synthetic_scene`, `kinect` as a bool) to
    `out`, whole or not at all.

    Returns:
        True when it was written, False when `out` already held this very scene (nothing done).

    Raises:
        OutputError: `out` holds another scene (the message lists the arguments that differ) or is a
            non-empty folder that is no scene, and `overwrite` is off.
        DatasetError: an argument out of range.
    """
    from neds_slam.datasets.sensor_noise import KinectNoise
    from neds_slam.datasets.synthetic import write_synthetic_scene

    out = Path(out)
    claim = FolderClaim.of(out, MARKER)
    if claim.own and not claim.differences(arguments):
        return False
    if claim.own and not overwrite:
        shown = "; ".join(claim.differences(arguments))
        raise OutputError(f"{out}: holds the synthetic scene made with other arguments ({shown}); pass "
                          "--overwrite to replace it, or choose another folder")
    claim.refuse_other("a synthetic scene", overwrite)
    staged = staging_folder(out)
    try:
        values = dict(arguments)
        kinect = values.pop("kinect", False)
        write_synthetic_scene(staged, kinect=KinectNoise() if kinect else None, **values)
        claim.write_marker(arguments, staged)
        install_folder(staged, out, remove=scene_files(out) + [out / MARKER])
    except OSError as error:
        shutil.rmtree(staged, ignore_errors=True)
        raise in_place_of(error, staged, out) from None
    except BaseException:
        shutil.rmtree(staged, ignore_errors=True)
        raise
    return True


def in_place_of(error: OSError, staged: Path, out: Path) -> OSError:
    """`error` naming the file under `out` that a file of `staged` (the hidden folder the scene is built
    in) would have become: the user knows `out`, never the staging folder."""
    names = []
    for name in (error.filename, error.filename2):
        try:
            names.append(str(out / Path(name).relative_to(staged)) if name is not None else None)
        except ValueError:
            names.append(name)  # not in the staging folder: already the user's path
    if names == [error.filename, error.filename2]:
        return error
    return type(error)(error.errno, error.strerror, names[0], None, names[1])

