"""Bad input through the `neds-slam` command line: each case exits 2 with one line that names the file or
key (`neds-slam: error: ...`), and nothing the user already had changes (checksums before and after)."""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from neds_slam.cli import main
from neds_slam.datasets.synthetic import write_synthetic_scene

TINY_CONFIG = ("base: ci\ndataset:\n  downscale: 1.0\ntracking:\n  iterations: 3\nmapping:\n  iterations: 3\n"
               "run:\n  warmup: false\n  eval_stride: 2\n  grid_frames: 1\n")


def checksums(*roots: Path) -> dict[str, str]:
    """sha256 of every file under the given folders (and of single files), keyed by path."""
    sums = {}
    for root in roots:
        paths = [root] if root.is_file() else sorted(p for p in root.rglob("*") if p.is_file())
        for path in paths:
            sums[str(path)] = hashlib.sha256(path.read_bytes()).hexdigest()
    return sums


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    """A 4-frame 48 x 32 scene, a tiny config, and a completed run of it (the things a user already has)."""
    root = tmp_path_factory.mktemp("bad_inputs")
    scene = write_synthetic_scene(root / "scene", frames=4, width=48, height=32, seed=1)
    config = root / "tiny.yaml"
    config.write_text(TINY_CONFIG)
    run = root / "done"
    assert main(["run", "--data", str(scene), "--config", str(config), "--out", str(run), "--device", "cpu",
                 "--no-progress"]) == 0
    return {"scene": scene, "config": config, "run": run, "root": root}


def run_cli(args: list[str], capsys) -> tuple[int, str]:
    """(exit code, stderr) of `neds-slam ARGS`; the output streams are read (and so emptied)."""
    code = main(args)
    return code, capsys.readouterr().err


def assert_one_line_error(code: int, err: str, *names: str) -> None:
    assert code == 2
    lines = [line for line in err.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("neds-slam: error: "), err
    for name in names:
        assert name in lines[0], (name, lines[0])


def run_args(workspace, out: Path, *extra: str, data: Path | None = None, config: Path | None = None) -> list[str]:
    return ["run", "--data", str(data or workspace["scene"]), "--config", str(config or workspace["config"]),
            "--out", str(out), "--device", "cpu", "--no-progress", *extra]


def copied_scene(workspace, tmp_path: Path) -> Path:
    scene = tmp_path / "scene"
    shutil.copytree(workspace["scene"], scene)
    return scene


# ------------------------------------------------------------------------------------ the output folder
def test_a_non_empty_folder_that_is_not_a_run_folder_is_refused(workspace, tmp_path, capsys):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "config.yml").write_text("my own notes\n")
    (out / "metrics.json").write_text("{\"mine\": 1}\n")
    before = checksums(out, workspace["scene"])
    code, err = run_cli(run_args(workspace, out), capsys)
    assert_one_line_error(code, err, str(out), "not a run folder", "--overwrite")
    assert checksums(out, workspace["scene"]) == before


def test_a_completed_run_is_not_overwritten_without_a_flag(workspace, capsys):
    before = checksums(workspace["run"])
    code, err = run_cli(run_args(workspace, workspace["run"]), capsys)
    assert_one_line_error(code, err, str(workspace["run"]), "completed run", "--resume", "--overwrite")
    assert checksums(workspace["run"]) == before


def test_resume_with_another_frame_range_is_refused(workspace, capsys):
    """The issue's case: `--resume --frames 0:2` on a completed 4-frame run used to replace it."""
    before = checksums(workspace["run"])
    code, err = run_cli(run_args(workspace, workspace["run"], "--resume", "--frames", "0:2"), capsys)
    assert_one_line_error(code, err, "config.yaml", "different config", "dataset.stop: ", " -> 2")
    assert checksums(workspace["run"]) == before


def test_resume_of_a_completed_run_ignores_the_progress_display(workspace, capsys):
    """The run was made with --no-progress; resuming with the bar on changes no result, so it is accepted
    (and, the run being complete, nothing is redone)."""
    before = checksums(workspace["run"])
    args = [a for a in run_args(workspace, workspace["run"], "--resume") if a != "--no-progress"]
    assert main(args) == 0
    assert "run already complete" in capsys.readouterr().out
    assert checksums(workspace["run"]) == before


def test_resume_of_a_completed_run_with_another_dataset_is_refused(workspace, tmp_path, capsys):
    """The same config on another --data printed the completed run's metrics as the other dataset's."""
    other = copied_scene(workspace, tmp_path)
    before = checksums(workspace["run"])
    code, err = run_cli(run_args(workspace, workspace["run"], "--resume", data=other), capsys)
    assert_one_line_error(code, err, str(workspace["run"]), "another sequence", str(workspace["scene"]), "--overwrite")
    assert checksums(workspace["run"]) == before


def test_resume_without_a_checkpoint_says_so_and_starts_at_frame_0(workspace, tmp_path, capsys):
    out = tmp_path / "started"
    out.mkdir()
    for name in ("config.yaml", "intrinsics.json"):  # killed before its first checkpoint
        shutil.copy(workspace["run"] / name, out / name)
    assert main(run_args(workspace, out, "--resume")) == 0
    assert "no checkpoint, starting from frame 0" in capsys.readouterr().out
    assert (out / "metrics.json").is_file()


def test_overwrite_replaces_a_run_and_removes_its_old_files(workspace, tmp_path, capsys):
    out = tmp_path / "old"
    shutil.copytree(workspace["run"], out)
    stale = out / "checkpoint.pt"
    stale.write_bytes(b"an old run's checkpoint")
    assert main(run_args(workspace, out, "--overwrite")) == 0
    assert not stale.exists() and (out / "metrics.json").is_file()


def test_overwrite_with_bad_input_keeps_the_old_run(workspace, tmp_path, capsys):
    """--overwrite removes the old run only once every check has passed: refused here (images too small),
    the old run is all still there."""
    out = tmp_path / "old"
    shutil.copytree(workspace["run"], out)
    before = checksums(out)
    code, err = run_cli(run_args(workspace, out, "--overwrite", "--downscale", "100"), capsys)
    assert_one_line_error(code, err, "dataset.downscale")
    assert checksums(out) == before


def test_a_folder_with_an_unreadable_run_config_is_one_line(workspace, tmp_path, capsys):
    out = tmp_path / "broken"
    shutil.copytree(workspace["run"], out)
    (out / "config.yaml").write_text("tracking: [1, 2\n")
    before = checksums(out)
    code, err = run_cli(run_args(workspace, out, "--resume"), capsys)
    assert_one_line_error(code, err, "config.yaml", "not a readable run config")
    assert checksums(out) == before


def test_outputs_follow_the_umask(workspace, tmp_path, capsys):
    """Run-folder files were created 0600 by mkstemp while the trajectories were 0644."""
    old = os.umask(0o022)
    try:
        assert main(run_args(workspace, tmp_path / "perm")) == 0
        assert main(["export", str(tmp_path / "perm"), "--ply", str(tmp_path / "map.ply")]) == 0
    finally:
        os.umask(old)
    for path in [*(tmp_path / "perm").iterdir(), tmp_path / "map.ply"]:
        assert path.stat().st_mode & 0o777 == 0o644, path


# ------------------------------------------------------------------------------- config and arguments
@pytest.mark.parametrize("yaml_text, names", [
    ("base: ci\ntracking:\n  iterations: -1\n", ["tracking.iterations", "-1", "[0, 1000000]"]),
    ("base: ci\nmapping:\n  every: 0\n", ["mapping.every", "0", "[1, 10000000]"]),
    ("base: ci\nmap:\n  initial_opacity: 2\n", ["map.initial_opacity"]),
    ("base: ci\ntracking:\n  iterationz: 3\n", ["iterationz", "tracking"]),
    ("base: ci\ntracking:\n  iterations: many\n", ["tracking.iterations", "expected an int"]),
    ("base: no_such_preset\n", ["bad.yaml", "no_such_preset"]),
    ("tracking: [1, 2\n", ["bad.yaml", "not valid YAML"]),
    ("", ["bad.yaml", "empty", "base:"]),
    ("base: ci\ntracking:\n  iterations: 3\n  iterations: 4\n", ["bad.yaml", "'iterations' twice", "line 4"]),
])
def test_a_bad_config_names_its_key_and_creates_nothing(workspace, tmp_path, capsys, yaml_text, names):
    config = tmp_path / "bad.yaml"
    config.write_text(yaml_text)
    out = tmp_path / "run"
    code, err = run_cli(run_args(workspace, out, config=config), capsys)
    assert_one_line_error(code, err, *names)
    assert not out.exists()


def test_a_downscale_that_leaves_no_image_names_the_key(workspace, tmp_path, capsys):
    out = tmp_path / "run"
    code, err = run_cli(run_args(workspace, out, "--downscale", "100"), capsys)
    assert_one_line_error(code, err, "dataset.downscale", "100")
    assert not out.exists()


@pytest.mark.parametrize("yaml_text, names", [
    ("base: ci\ndataset:\n  downscale: 1.0\ntracking:\n  icp: {levels: 7}\n", ["tracking.icp.levels", "48 x 32", "at most 6"]),
    ("base: ci\ndataset:\n  downscale: 1.0\ntracking:\n  coarse_iterations: 2\n  coarse_factor: 40\n", ["tracking.coarse_factor", "48 x 32"]),
])
def test_a_pyramid_deeper_than_the_frames_names_its_key_before_the_run(workspace, tmp_path, capsys, yaml_text,
                                                                       names):
    """Tracking pyramids that would halve the 48 x 32 frames below a pixel are refused before the first
    frame, in one line naming the key (they used to fail mid-run with a traceback)."""
    config = tmp_path / "deep.yaml"
    config.write_text(yaml_text)
    out = tmp_path / "run"
    code, err = run_cli(run_args(workspace, out, config=config), capsys)
    assert_one_line_error(code, err, *names)
    assert not out.exists()


def test_a_frame_range_that_selects_nothing_names_the_folder(workspace, tmp_path, capsys):
    code, err = run_cli(run_args(workspace, tmp_path / "run", "--frames", "10:20"), capsys)
    assert_one_line_error(code, err, str(workspace["scene"]), "selects none")


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA device")
def test_cuda_without_a_gpu_is_refused_before_anything_is_created(workspace, tmp_path, capsys):
    out = tmp_path / "run"
    args = run_args(workspace, out)
    args[args.index("--device") + 1] = "cuda"
    code, err = run_cli(args, capsys)
    assert_one_line_error(code, err, "--device", "no CUDA device")
    assert not out.exists()


def test_an_unknown_device_is_refused(workspace, tmp_path, capsys):
    args = run_args(workspace, tmp_path / "run")
    args[args.index("--device") + 1] = "tpu"
    code, err = run_cli(args, capsys)
    assert_one_line_error(code, err, "--device", "tpu")


@pytest.mark.parametrize("command", ["run", "render", "sweep"])
def test_an_empty_device_is_refused_instead_of_meaning_the_default(workspace, tmp_path, capsys, command):
    """`--device ''` (an unset variable) silently ran on the default device; it is one line, as an empty
    path is, before anything is created."""
    from neds_slam.commands.options import pick_device
    from neds_slam.common.errors import UserError

    with pytest.raises(UserError, match="--device: empty"):
        pick_device("")
    out = tmp_path / "out"
    args = {"run": run_args(workspace, out), "render": ["render", str(tmp_path / "no_run"), "--out", str(out)],
            "sweep": ["sweep", "vcvp", "--out", str(out)]}[command]
    if "--device" in args:
        args[args.index("--device") + 1] = ""
    else:
        args += ["--device", ""]
    code, err = run_cli(args, capsys)
    assert_one_line_error(code, err, "--device", "empty")
    assert not out.exists()


def test_debug_shows_the_traceback(workspace, tmp_path):
    from neds_slam.configs import ConfigError

    config = tmp_path / "bad.yaml"
    config.write_text("base: ci\nmapping:\n  every: 0\n")
    with pytest.raises(ConfigError, match="mapping.every"):
        main(run_args(workspace, tmp_path / "run", "--debug", config=config))


# ------------------------------------------------------------------------------------------ the data
def test_a_missing_data_folder_is_named(workspace, tmp_path, capsys):
    code, err = run_cli(run_args(workspace, tmp_path / "run", data=tmp_path / "nowhere"), capsys)
    assert_one_line_error(code, err, "nowhere")


def test_a_corrupt_jpeg_in_the_last_frame_stops_the_run_before_its_first_frame(workspace, tmp_path, capsys):
    """Zeroed bytes in the middle of a JPEG that still ends properly: found by the up-front check, so no
    frame is processed and no run folder is made."""
    scene = copied_scene(workspace, tmp_path)
    jpeg = scene / "results" / "frame000003.jpg"
    data = bytearray(jpeg.read_bytes())
    data[len(data) // 3: len(data) // 3 + 300] = bytes(300)
    jpeg.write_bytes(bytes(data))
    before = checksums(scene)
    out = tmp_path / "run"
    code, err = run_cli(run_args(workspace, out, data=scene), capsys)
    assert_one_line_error(code, err, "frame000003.jpg", "corrupt JPEG data")
    assert not out.exists() and checksums(scene) == before


def test_a_truncated_depth_png_is_named(workspace, tmp_path, capsys):
    scene = copied_scene(workspace, tmp_path)
    png = scene / "results" / "depth000002.png"
    png.write_bytes(png.read_bytes()[:100])
    code, err = run_cli(run_args(workspace, tmp_path / "run", data=scene), capsys)
    assert_one_line_error(code, err, "depth000002.png", "truncated")


def test_a_depth_image_of_another_size_is_named(workspace, tmp_path, capsys):
    from neds_slam.datasets.image_io import write_depth

    scene = copied_scene(workspace, tmp_path)
    write_depth(scene / "results" / "depth000001.png", np.ones((16, 16)), 6553.5)
    code, err = run_cli(run_args(workspace, tmp_path / "run", data=scene), capsys)
    assert_one_line_error(code, err, "depth000001.png", "16x16")


@pytest.mark.parametrize("line, names", [("fx: -16.0", ["fx", "out of range", "(0, 1000000]"]), ("fx: sixteen", ["fx", "finite number"]),
                                         ("width: 47.5", ["width", "positive integer"])])
def test_bad_intrinsics_name_the_file_and_key(workspace, tmp_path, capsys, line, names):
    scene = copied_scene(workspace, tmp_path)
    camera = scene / "camera.yaml"
    key = line.split(":")[0]
    camera.write_text("\n".join(line if row.startswith(f"{key}:") else row for row in camera.read_text().splitlines()) + "\n")
    code, err = run_cli(run_args(workspace, tmp_path / "run", data=scene), capsys)
    assert_one_line_error(code, err, "camera.yaml", *names)


def test_an_unwritable_output_folder_is_one_line(workspace, tmp_path, capsys):
    if os.geteuid() == 0:
        pytest.skip("root writes through any permission bits")
    parent = tmp_path / "locked"
    parent.mkdir()
    parent.chmod(0o500)
    try:
        code, err = run_cli(run_args(workspace, parent / "run"), capsys)
    finally:
        parent.chmod(0o700)
    assert_one_line_error(code, err, "run", "ermission")


def test_a_full_disk_or_a_permission_error_is_one_line(capsys):
    """File-system failures anywhere in a command (here raised directly) print the file and the reason."""
    import errno

    from neds_slam.cli import run_guarded

    def full_disk():
        raise OSError(errno.ENOSPC, "No space left on device", "/runs/room0/map.pt")

    assert run_guarded(full_disk) == 2
    assert capsys.readouterr().err == "neds-slam: error: /runs/room0/map.pt: No space left on device\n"

    def denied():
        raise PermissionError(errno.EACCES, "Permission denied", "/runs")

    assert run_guarded(denied) == 2
    assert capsys.readouterr().err == "neds-slam: error: /runs: Permission denied\n"

    def bug():
        raise KeyError("a bug keeps its traceback")

    with pytest.raises(KeyError):
        run_guarded(bug)


# ------------------------------------------------------------------- one writer, empty results, the report
def test_a_second_writer_into_a_live_run_folder_is_refused_and_changes_nothing(workspace, tmp_path, capsys):
    """While another process holds a run folder's lock, `run`, `run --resume` and `run --overwrite` into it
    exit 2 naming the folder and the holder's pid, and the first run's files stay as they are."""
    from tests.neds_slam.common.test_locks import Holder

    out = tmp_path / "live"
    shutil.copytree(workspace["run"], out)
    before = checksums(out)
    holder = Holder(out)
    try:
        for extra in ((), ("--resume",), ("--overwrite",)):
            code, err = run_cli(run_args(workspace, out, *extra), capsys)
            assert_one_line_error(code, err, str(out), "in use by the run", f"pid {holder.pid}")
    finally:
        holder.release()
    assert checksums(out) == before


def test_resume_and_overwrite_together_are_refused(workspace, capsys):
    """`--resume --overwrite` replaced a finished run; now it is one line and the run is kept."""
    before = checksums(workspace["run"])
    code, err = run_cli(run_args(workspace, workspace["run"], "--resume", "--overwrite"), capsys)
    assert_one_line_error(code, err, "--resume and --overwrite", "choose one")
    assert checksums(workspace["run"]) == before


def test_a_run_whose_map_prunes_to_nothing_fails_and_keeps_its_trajectory(workspace, tmp_path, capsys):
    """An in-range pruning threshold above the new Gaussians' opacity empties the map: the run stops with one
    line and exit 2 (it exited 0 with 0 Gaussians and PSNR 7 dB), keeping the trajectory so far."""
    config = tmp_path / "prune_all.yaml"
    config.write_text(TINY_CONFIG + "pruning:\n  min_opacity: 0.99\n")
    out = tmp_path / "run"
    code, err = run_cli(run_args(workspace, out, config=config), capsys)
    assert_one_line_error(code, err, str(out), "the map is empty after frame 0", "pruning")
    assert not (out / "metrics.json").exists() and (out / "checkpoint.pt").is_file()
    poses = [line for line in (out / "trajectory_est.txt").read_text().splitlines() if not line.startswith("#")]
    assert len(poses) == 1


def test_a_run_with_one_valid_depth_pixel_per_frame_is_degenerate(workspace, tmp_path, capsys):
    """Frames with a single valid depth pixel each give a map of a few Gaussians: exit 2, 'degenerate', no
    metrics, and the map, trajectories and checkpoint kept."""
    from neds_slam.datasets.image_io import read_depth_raw, write_depth

    scene = copied_scene(workspace, tmp_path)
    for png in sorted((scene / "results").glob("depth*.png")):
        depth = read_depth_raw(png).astype(np.float64)
        single = np.zeros_like(depth)
        single[16, 24] = depth[16, 24]
        write_depth(png, single, 1.0)
    out = tmp_path / "run"
    code, err = run_cli(run_args(workspace, out, data=scene), capsys)
    assert_one_line_error(code, err, str(out), "the map is degenerate", "Gaussians, fewer than 16", "depth")
    assert not (out / "metrics.json").exists()
    assert all((out / name).is_file() for name in ("map.pt", "trajectory_est.txt", "checkpoint.pt"))


def test_lpips_weights_that_are_not_lpips_weights_stop_the_run_before_its_first_frame(workspace, tmp_path, capsys):
    """A `run.lpips_weights` file that exists but holds something else crashed the run after its whole loop;
    now it is one line naming the key and file, and no run folder is made."""
    weights = tmp_path / "alex.pth"
    torch.save({"features.0.weight": torch.zeros(2)}, weights)
    for content in (None, b"not a torch file"):
        if content is not None:
            weights.write_bytes(content)
        config = tmp_path / "lpips.yaml"
        config.write_text(TINY_CONFIG + f"  lpips_weights: {weights}\n")
        out = tmp_path / "run"
        code, err = run_cli(run_args(workspace, out, config=config), capsys)
        assert_one_line_error(code, err, "run.lpips_weights", str(weights))
        assert not out.exists()


SEMANTIC_CONFIG = TINY_CONFIG + "semantics:\n  enabled: true\n  num_classes: 16\n"


def test_a_label_id_at_or_above_the_class_count_stops_the_run_before_its_first_frame(workspace, tmp_path, capsys):
    """A label id of 200 in the last frame (16 classes) was found only when that frame was reached; now the
    up-front check names the label file, and no run folder is made."""
    from neds_slam.datasets.image_io import read_labels

    scene = copied_scene(workspace, tmp_path)
    png = scene / "semantic" / "semantic000003.png"
    labels = read_labels(png).astype(np.uint8)
    labels[5, 7] = 200
    import cv2

    assert cv2.imwrite(str(png), labels)
    config = tmp_path / "semantic.yaml"
    config.write_text(SEMANTIC_CONFIG)
    out = tmp_path / "run"
    code, err = run_cli(run_args(workspace, out, data=scene, config=config), capsys)
    assert_one_line_error(code, err, "semantic000003.png", "class id 200", "class count 16")
    assert not out.exists()


def test_a_broken_feature_file_stops_the_run_before_its_first_frame(workspace, tmp_path, capsys):
    """`semantics.features: files` with the last frame's .npy cut short (or of another channel count) was
    found only at that frame; now each file's header is read up front and the file named."""
    scene = copied_scene(workspace, tmp_path)
    (scene / "features").mkdir()
    for index in range(4):
        np.save(scene / "features" / f"{index:06d}.npy", np.zeros((4, 6, 8), np.float16))
    config = tmp_path / "features.yaml"
    config.write_text(SEMANTIC_CONFIG + "  features: files\n")
    out = tmp_path / "run"
    last = scene / "features" / "000003.npy"
    for broken in (last.read_bytes()[:100], None):
        if broken is None:
            np.save(last, np.zeros((4, 6, 5), np.float16))
        else:
            last.write_bytes(broken)
        code, err = run_cli(run_args(workspace, out, data=scene, config=config), capsys)
        assert_one_line_error(code, err, "000003.npy")
        assert not out.exists()


def test_a_second_writer_of_an_export_render_or_synth_output_is_refused(workspace, tmp_path, capsys):
    """While another process holds an output (a render folder, a PLY file, a synthetic scene folder), the
    command writing it exits 2 naming the output and that process's pid, and writes nothing there."""
    from tests.neds_slam.common.test_locks import Holder

    for output, args in ((tmp_path / "frames", ["render", str(workspace["run"]), "--out", str(tmp_path / "frames")]),
                         (tmp_path / "map.ply", ["export", str(workspace["run"]), "--ply", str(tmp_path / "map.ply")]),
                         (tmp_path / "room", ["synth", str(tmp_path / "room"), "--frames", "2", "--width", "32",
                                              "--height", "24"])):
        holder = Holder(output)
        try:
            code, err = run_cli(args, capsys)
            assert_one_line_error(code, err, str(output), f"pid {holder.pid}")
        finally:
            holder.release()
        assert not output.exists()


def test_a_run_whose_map_blows_up_to_nan_is_not_a_success(workspace, tmp_path, capsys):
    """In-range but absurd mapping learning rates (1000) fill the map with NaN: the run exited 0 with metrics
    (PSNR 8 dB) from a map nothing can render; now it says the map is not finite, exits 2 without metrics and
    keeps the map and trajectories to look at."""
    config = tmp_path / "blow_up.yaml"
    config.write_text(TINY_CONFIG.replace("mapping:\n  iterations: 3\n", "mapping:\n  iterations: 3\n  lr:\n"
                                          "    means: 1000.0\n    log_radii: 1000.0\n    opacity_logits: 1000.0\n"))
    out = tmp_path / "run"
    code, err = run_cli(run_args(workspace, out, config=config), capsys)
    assert_one_line_error(code, err, str(out), "the map is not finite", "NaN or infinite", "mapping.lr")
    assert not (out / "metrics.json").exists()
    assert all((out / name).is_file() for name in ("map.pt", "trajectory_est.txt"))


def test_empty_values_in_a_run_config_and_absurd_class_ids_are_refused_before_the_first_frame(workspace, tmp_path,
                                                                                             capsys):
    """`run.lpips_weights: ''` said ': : not a file'; a classes.json listing ids as an array was read as ids,
    and one with id 10^8 built a palette of 10^8 colours: each is one line naming the key or file."""
    config = tmp_path / "lpips.yaml"
    config.write_text(TINY_CONFIG + "  lpips_weights: ''\n")
    code, err = run_cli(run_args(workspace, tmp_path / "run", config=config), capsys)
    assert_one_line_error(code, err, "run.lpips_weights: '': an empty path")
    from neds_slam.datasets.errors import DatasetError
    from neds_slam.datasets.files import read_num_classes

    classes = tmp_path / "classes.json"
    for text, words in (("[1, 2]", "expected a JSON object"), ('{"0": "a", "100000000": "b"}', "class id 100000000")):
        classes.write_text(text)
        with pytest.raises(DatasetError, match=words):
            read_num_classes(classes)


def test_a_viewer_host_without_a_viewer_and_an_output_under_a_file_are_one_clear_line(workspace, tmp_path, capsys):
    """`run --viewer-host ADDR` without `--viewer` was dropped without a word; `export --ply afile/x.ply` (afile
    a file) said the folder 'does not exist'. Each now says what is wrong."""
    for host in ("0.0.0.0", "127.0.0.1"):  # the default too, when given
        args = run_args(workspace, tmp_path / "run") + ["--viewer-host", host]
        code, err = run_cli(args, capsys)
        assert_one_line_error(code, err, "--viewer-host: given without --viewer")
    assert not (tmp_path / "run").exists()
    from neds_slam.common.outputs import check_output_file
    from neds_slam.common.errors import OutputError

    afile = tmp_path / "afile"
    afile.write_text("mine")
    with pytest.raises(OutputError, match=r"cannot write, folder .*afile is a file, not a folder"):
        check_output_file(afile / "x.ply", "--ply", inputs=(), overwrite=False)
