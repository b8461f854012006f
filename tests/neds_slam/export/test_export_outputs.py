"""`neds-slam export` keeps what the user has: never the run's own files, an existing file only with
--overwrite, numbers in range, and a damaged map refused (by render too) with one line."""

from __future__ import annotations

import contextlib
import hashlib

import pytest
import torch

from neds_slam.cli import main
from neds_slam.slam.map.gaussian_map import GaussianMap
from tests.neds_slam.export.export_fixtures import make_map, one_line_error


def digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()




@pytest.mark.parametrize("name", ["map.pt", "config.yaml", "trajectory_est.txt", "intrinsics.json"])
def test_an_export_onto_a_file_of_the_run_is_refused_even_with_overwrite(run_dir, capsys, name):
    """The issue's case: `--ply RUN/map.pt` replaced the map with a PLY (every later command failed)."""
    target = run_dir / name
    if not target.exists():
        target.write_text("base: ci\n")
    before = digest(target)
    for extra in ([], ["--overwrite"]):
        assert main(["export", str(run_dir), "--ply", str(target), *extra]) == 2
        one_line_error(capsys, str(target), "an input of this command")
    assert digest(target) == before


def test_an_existing_file_is_replaced_only_with_overwrite(run_dir, tmp_path, capsys):
    """An unrelated file (read-only too) is refused; --overwrite replaces it with the export."""
    mine = tmp_path / "mine.usda"
    mine.write_text("my own stage")
    mine.chmod(0o444)
    assert main(["export", str(run_dir), "--usd", str(mine)]) == 2
    one_line_error(capsys, "mine.usda", "exists", "--overwrite")
    assert mine.read_text() == "my own stage"
    assert main(["export", str(run_dir), "--usd", str(mine), "--overwrite"]) == 0
    assert mine.read_text().startswith("#usda")


@pytest.mark.parametrize("value", ["nan", "-1", "0", "inf", "1e308"])
def test_sigma_k_out_of_range_is_refused(run_dir, tmp_path, capsys, value):
    """NaN, negative, zero and overflowing (1e308: inf in float32) sphere radii were written; now refused
    before anything is written."""
    assert main(["export", str(run_dir), "--usd", str(tmp_path / "x.usda"), "--sigma-k", value]) == 2
    one_line_error(capsys, "--sigma-k", "out of range", "(0, 100]")
    assert not (tmp_path / "x.usda").exists()


def test_a_map_with_a_nan_gaussian_is_refused_by_export_and_render(tmp_path, capsys):
    """One NaN Gaussian rendered an all-black orbit (exit 0) while export refused the map; now both refuse
    it, naming the file, the quantity and the Gaussian."""
    gmap = make_map(16)
    means = gmap.means.clone()
    means[5, 1] = float("nan")
    path = tmp_path / "bad.pt"
    GaussianMap.from_tensors(means, gmap.radii, gmap.opacities, gmap.colors).save(path)
    assert main(["render", "--map", str(path), "--trajectory", "orbit", "--orbit-frames", "2", "--out",
                 str(tmp_path / "r"), "--width", "16", "--height", "12", "--device", "cpu"]) == 2
    one_line_error(capsys, "bad.pt", "means is not finite at Gaussian 5")
    assert main(["export", str(tmp_path), "--map", str(path), "--ply", str(tmp_path / "x.ply")]) == 2
    one_line_error(capsys, "bad.pt", "means is not finite at Gaussian 5")
    assert not (tmp_path / "r").exists() and not (tmp_path / "x.ply").exists()


@pytest.mark.parametrize("content", [b"", b"not a torch file", None])
def test_a_corrupt_map_is_one_line_without_torchs_advice(run_dir, tmp_path, capsys, content):
    """A truncated, foreign or pickled-object map.pt is one line, never torch's weights_only=False advice."""
    path = run_dir / "map.pt"
    if content is None:
        torch.save({"tensors": ValueError("a Python object, not tensors")}, path)
    else:
        path.write_bytes(content)
    assert main(["export", str(run_dir), "--ply", str(tmp_path / "x.ply")]) == 2
    line = one_line_error(capsys, "map.pt", "cannot load the map")
    assert "weights_only" not in line


def test_a_map_file_given_as_the_run_folder_says_so(run_dir, tmp_path, capsys):
    """RUN_DIR naming the map file itself is one line that points to --map, not 'map.pt/map.pt'."""
    assert main(["export", str(run_dir / "map.pt"), "--ply", str(tmp_path / "x.ply")]) == 2
    one_line_error(capsys, "is a file, not a run folder", "--map")


def test_a_torch_file_that_is_no_map_is_one_plain_line(run_dir, tmp_path, capsys):
    """A torch file holding a list is refused without Python's internals in the message."""
    import torch

    torch.save([1, 2, 3], tmp_path / "list.pt")
    assert main(["export", str(run_dir), "--map", str(tmp_path / "list.pt"), "--ply", str(tmp_path / "x.ply")]) == 2
    message = one_line_error(capsys, "not a map neds-slam wrote")
    assert "AttributeError" not in (message or "")


@contextlib.contextmanager
def small_file_limit():
    """Writes past 2 KB fail with EFBIG in this process (RLIMIT_FSIZE, SIGXFSZ ignored): a disk that fills
    midway through an export, for real, in USD's C++ writer as in Python's. Held only around the command:
    pytest's own report, written to a log file of any size, must not meet the limit."""
    import resource
    import signal

    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    old_handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (2048, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, old_handler)


@pytest.mark.parametrize("flag, name", [("--usd", "x.usdc"), ("--usd", "x.usda"), ("--ply", "x.ply")])
def test_a_disk_that_fills_during_an_export_is_one_line_naming_the_file(run_dir, tmp_path, capsys, flag, name):
    """A USD export that hit a full disk was a traceback of USD's C++ errors (naming the temporary file), the
    PLY one a line without the file; both now say `OUT: cannot write: <reason>`, and leave no file behind."""
    out = tmp_path / "out"
    out.mkdir()
    with small_file_limit():
        code = main(["export", str(run_dir), flag, str(out / name)])
    assert code == 2
    line = one_line_error(capsys, f"{out / name}: cannot write: File too large")
    assert ".tmp" not in line
    assert list(out.iterdir()) == []
