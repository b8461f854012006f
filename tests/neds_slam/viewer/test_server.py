"""The viewer's server and page: it starts and stops cleanly and serves its page, a real headless browser
shows a saved map's splats, and a running SLAM's updates reach the page. Needs viser (the `viewer` extra,
in `dev`); the browser tests need Chromium (Debian's `chromium`, which .ci/run installs) and skip without."""

from __future__ import annotations

import shutil
import socket
import subprocess
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import torch

viser = pytest.importorskip("viser", reason="the viewer needs viser: pip install -e '.[viewer]'")

from neds_slam.slam.map.gaussian_map import GaussianMap  # noqa: E402
from neds_slam.viewer.server import MapViewer, ViewerAddressError, ViewerUnavailable, check_host  # noqa: E402

CHROMIUM = next((shutil.which(name) for name in ("chromium", "chromium-browser", "google-chrome") if shutil.which(name)),
                None)
needs_browser = pytest.mark.skipif(CHROMIUM is None, reason="no Chromium on this machine (apt-get install chromium); "
                                                            "the headless-browser checks of the viewer are skipped")


def screenshot(url: str, path: Path) -> np.ndarray:
    """A 900 x 650 headless-Chromium screenshot of `url` (software WebGL), as uint8 [H, W, 3] RGB."""
    import cv2

    subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                    "--hide-scrollbars", "--window-size=900,650", "--virtual-time-budget=15000",
                    f"--screenshot={path}", url], check=True, timeout=120, capture_output=True)
    return cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)


def _port_is_open(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_server_starts_serves_its_page_and_stops():
    viewer = MapViewer(port=0)
    try:
        assert viewer.port > 0 and viewer.url.startswith("http://localhost:")
        page = urllib.request.urlopen(viewer.url, timeout=10).read().decode("utf-8", "replace")
        assert "<html" in page.lower()
        assert not viewer.has_clients()
    finally:
        viewer.stop()
    deadline = time.time() + 10
    while _port_is_open(viewer.port) and time.time() < deadline:
        time.sleep(0.2)
    assert not _port_is_open(viewer.port)


def test_binding_beyond_localhost_is_warned_about():
    with pytest.warns(UserWarning, match="anyone who can reach this port"):
        check_host("0.0.0.0")
    check_host("127.0.0.1")  # silent


def test_a_missing_viser_is_one_clear_error(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_viser(name, *args, **kwargs):
        if name == "viser":
            raise ImportError("No module named 'viser'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_viser)
    with pytest.raises(ViewerUnavailable, match=r"--viewer: needs viser .*pip install"):
        MapViewer(port=0)


def _green_plane_run(folder: Path) -> Path:
    """A run folder with only a map.pt: a 1 m square of bright green Gaussians 2 m in front of the origin."""
    folder.mkdir()
    u, v = torch.meshgrid(torch.linspace(-0.5, 0.5, 40), torch.linspace(-0.5, 0.5, 40), indexing="ij")
    means = torch.stack([u.reshape(-1), v.reshape(-1), torch.full((1600,), 2.0)], dim=-1)
    colors = torch.tensor([0.1, 0.9, 0.1]).expand(1600, 3).clone()
    GaussianMap.from_tensors(means, torch.full((1600,), 0.02), torch.full((1600,), 0.95), colors).save(folder / "map.pt")
    return folder


@needs_browser
def test_the_page_of_a_saved_map_shows_its_splats(tmp_path):
    from neds_slam.commands.view import serve

    viewer = serve(_green_plane_run(tmp_path / "run"), port=0)
    try:
        image = screenshot(viewer.url, tmp_path / "page.png")
    finally:
        viewer.stop()
    assert image.std() > 5, "blank page"
    r, g, b = (image[..., i].astype(int) for i in range(3))
    green = (g > 180) & (g - r > 60) & (g - b > 60)  # the page shades colours lighter than the map's
    assert green.sum() > 3000, f"only {green.sum()} green pixels: the splats are not drawn"


@needs_browser
def test_updates_from_a_running_slam_reach_the_page(tmp_path):
    """A short SLAM run with the live viewer (its page counted as open, throttling off): the page opened
    afterwards shows what the updates sent (the server keeps the scene), unlike an empty viewer's page."""
    from neds_slam import datasets
    from neds_slam.run import pipeline
    from neds_slam.configs import load_config
    from neds_slam.datasets.synthetic import write_synthetic_scene
    from neds_slam.viewer.live import LiveViewer

    scene = write_synthetic_scene(tmp_path / "scene", frames=3, width=48, height=32, seed=0)
    config = load_config("synthetic", overrides={"tracking": {"iterations": 3}, "mapping": {"iterations": 3},
                                                 "run": {"progress": False, "warmup": False}})
    empty = MapViewer(port=0)
    try:
        baseline = screenshot(empty.url, tmp_path / "empty.png")
    finally:
        empty.stop()
    viewer = MapViewer(port=0)
    viewer.has_clients = lambda: True  # as if a page were open during the run
    try:
        dataset = datasets.open(scene, config.dataset)
        observer = LiveViewer(viewer, dataset.gt_world_from_camera(), map_every_s=0.0, frame_every_s=0.0)
        pipeline.run(dataset, config, tmp_path / "run", device="cpu", observer=observer)
        assert observer.updates == 3
        image = screenshot(viewer.url, tmp_path / "live.png")
    finally:
        viewer.stop()
    changed = np.abs(image.astype(int) - baseline.astype(int)).sum(axis=-1) > 60
    assert changed.sum() > 5000, f"only {changed.sum()} pixels differ from an empty viewer"


def test_a_closed_page_costs_nothing():
    """With no page open the observer returns before touching the map (no render, no copy)."""
    from neds_slam.viewer.live import LiveViewer

    class NoPage:
        def has_clients(self):
            return False

    class Untouchable:
        def __getattr__(self, name):
            raise AssertionError(f"the observer read slam.{name} with no page open")

    class Report:
        skipped = None

    observer = LiveViewer(NoPage())
    observer(Untouchable(), Report(), None)
    assert observer.updates == 0


def _within(seconds: float, body):
    """body()'s result, run in a thread that must end within `seconds` (the case tested used to hang)."""
    import threading

    result = {}
    thread = threading.Thread(target=lambda: result.setdefault("value", body()), daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), f"still running after {seconds} s: it hangs"
    return result["value"]


TEST_NET = "203.0.113.7"  # TEST-NET-3 (RFC 5737): never an address of this machine


@pytest.mark.parametrize("argv, option", [
    (["view", "{run}", "--host", TEST_NET, "--port", "0"], "--host"),
    (["run", "--data", "{run}", "--out", "{out}", "--viewer", "0", "--viewer-host", TEST_NET], "--viewer-host"),
])
def test_an_address_not_on_this_machine_is_one_line_not_a_hang(tmp_path, capsys, argv, option):
    """view --host and run --viewer-host with an address not on the machine hung without a word (viser
    retried the bind forever); each is now one line naming the option, before the map or data is read."""
    from neds_slam.cli import build_parser, main

    build_parser()  # every command module imported here, not in the thread timed below
    run = _green_plane_run(tmp_path / "run")
    argv = [a.format(run=run, out=tmp_path / "out") for a in argv]
    assert _within(120, lambda: main(argv)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"neds-slam: error: {option} {TEST_NET}: "), err
    assert "not an address of this machine" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_a_busy_port_is_replaced_by_the_next_with_a_line(capsys):
    """A busy port was silently replaced by the next one; the viewer now says which port it used instead."""
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        viewer = _within(60, lambda: MapViewer(port=port))
        try:
            assert viewer.port != port
            out = capsys.readouterr().out
            assert f"viewer: port {port} is in use on 127.0.0.1; using {viewer.port} instead" in out
        finally:
            viewer.stop()


def test_an_ipv6_url_has_its_brackets():
    """The page's URL of an IPv6 host is http://[::1]:PORT (it was printed as http://::1:PORT)."""
    from neds_slam.viewer.server import viewer_url

    assert viewer_url("::1", 8080) == "http://[::1]:8080"
    assert viewer_url("127.0.0.1", 8080) == "http://localhost:8080"
    assert viewer_url("0.0.0.0", 80) == "http://0.0.0.0:80"
    try:
        viewer = _within(60, lambda: MapViewer(port=0, host="::1"))
    except ViewerAddressError:
        pytest.skip("no IPv6 loopback on this machine")
    try:
        assert viewer.url == f"http://[::1]:{viewer.port}"
        assert "<html" in urllib.request.urlopen(viewer.url, timeout=10).read().decode("utf-8", "replace").lower()
    finally:
        viewer.stop()


def test_an_empty_host_is_refused_not_every_interface():
    """`view --host ''` (an unset variable) listened on every interface and printed http://:PORT; it is refused
    naming the option."""
    from neds_slam.viewer.server import ViewerAddressError, check_listen_address

    for host in ("", "  "):
        with pytest.raises(ViewerAddressError, match=r"^--host: empty \(an unset variable\?\)"):
            check_listen_address(host)
