"""`--ray` with Ray's token authentication: the one-line fix when the cluster refuses this machine, and the
steps docs/sweeps.md gives (a token made with `ray get-auth-token --generate`, a head started with it, a
sweep through it) against the Ray version installed."""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import types
from pathlib import Path

import pytest

from neds_slam.common.errors import UserError
from neds_slam.sweeps.backends import RayBackend, ray_connect_problem

REPO = Path(__file__).resolve().parents[3]
NO_TOKEN = ("Token authentication is enabled on this client, but it has no token or the cluster has token "
            "authentication disabled. To connect to a cluster with token authentication, run `ray get-auth-token` ...")
WRONG_TOKEN = "RPC error: InvalidAuthToken: Authentication token is missing or incorrect. To connect ..."


class AuthenticationError(ConnectionError):
    """Ray's ray.exceptions.AuthenticationError is a ConnectionError of this name."""


@pytest.mark.parametrize("error", [AuthenticationError(NO_TOKEN), AuthenticationError(WRONG_TOKEN),
                                   ConnectionError(WRONG_TOKEN)])
def test_an_authentication_failure_names_the_token_fix(error):
    """Ray 2.61's refusals (no token, a wrong one) were reported as 'no Ray cluster could be reached ...
    start one with ray start --head', which a running cluster does not need; now the line names the token."""
    message = ray_connect_problem("10.0.0.1:6379", error)
    assert message.startswith("--ray 10.0.0.1:6379: the Ray cluster refused the connection")
    assert "ray get-auth-token" in message and "RAY_AUTH_TOKEN" in message and "\n" not in message
    assert "ray start --head" not in message


def test_an_unreachable_cluster_still_says_how_to_start_one():
    """A connection error without authentication in it keeps the old advice."""
    message = ray_connect_problem("auto", ConnectionError("Could not find any running Ray instance.\nmore"))
    assert message == ("--ray auto: no Ray cluster could be reached (Could not find any running Ray instance.); "
                       "start one with `ray start --head` (docs/sweeps.md)")


def test_the_backend_maps_ray_init_errors_to_one_user_error(monkeypatch):
    """RayBackend turns ray.init's AuthenticationError into the one-line UserError (a stand-in `ray`)."""
    def init(**kwargs):
        raise AuthenticationError(NO_TOKEN)

    fake = types.SimpleNamespace(is_initialized=lambda: False, init=init)
    monkeypatch.setitem(sys.modules, "ray", fake)
    with pytest.raises(UserError, match=r"^--ray auto: the Ray cluster refused the connection.*ray get-auth-token"):
        RayBackend("auto")


def test_an_address_nothing_listens_on_is_one_line_not_a_silent_wait(monkeypatch):
    """`--ray 127.0.0.1:PORT` with nothing listening waited over 600 s in ray.init's retries; the address is
    tried first (TCP, bounded) and refused in one line naming it, before Ray is asked."""
    def init(**kwargs):
        raise AssertionError("ray.init must not be reached")

    monkeypatch.setitem(sys.modules, "ray", types.SimpleNamespace(is_initialized=lambda: False, init=init))
    port = _free_port()
    for address in (f"127.0.0.1:{port}", f"ray://127.0.0.1:{port}"):
        with pytest.raises(UserError, match=rf"^--ray {address}: nothing answers there \(.*\); start the cluster"):
            RayBackend(address)
    with socket.socket() as listening:  # something that accepts: no complaint, Ray is asked
        listening.bind(("127.0.0.1", 0))
        listening.listen()
        from neds_slam.sweeps.backends import unreachable_address_problem

        assert unreachable_address_problem(f"127.0.0.1:{listening.getsockname()[1]}") is None
    assert unreachable_address_problem("auto") is None


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


SPEC = """\
datasets:
  - name: room
    synthetic: {frames: 2, width: 32, height: 24}
configs:
  - name: tiny
    config: ci
    overrides: {tracking.iterations: 2, mapping.iterations: 2, dataset.downscale: 1}
"""


def test_the_documented_token_steps_run_a_sweep(tmp_path):
    """docs/sweeps.md's steps with the installed Ray: `ray get-auth-token --generate`, `ray start --head`,
    then a one-run sweep through the cluster (exit 0, the run done); a machine without the token gets the
    one-line fix, exit 2."""
    pytest.importorskip("ray", reason="ray is not installed (pip install 'wsplat-neds-slam[ray]')")
    ray_cli = [sys.executable, "-c", "import sys; from ray.scripts.scripts import main; sys.exit(main())"]
    short = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))  # Ray's socket paths must stay short
    home, stranger = short / "home", short / "stranger"
    home.mkdir(), stranger.mkdir()
    base = {k: v for k, v in os.environ.items() if not k.startswith(("RAY_ADDRESS", "RAY_AUTH"))}
    base["RAY_USAGE_STATS_ENABLED"] = "0"
    subprocess.run(ray_cli + ["get-auth-token", "--generate"], env={**base, "HOME": str(home)}, check=True,
                   capture_output=True, timeout=120)
    token = home / ".ray" / "auth_token"
    assert token.is_file()
    # The token by its path, the HOME kept: Warp's kernel cache (~/.cache/warp) spares the run a rebuild.
    env = {**base, "RAY_AUTH_TOKEN_PATH": str(token)}
    port = _free_port()
    head = subprocess.Popen(ray_cli + ["start", "--head", "--block", f"--port={port}", "--node-ip-address=127.0.0.1",
                                       "--num-cpus=1", "--include-dashboard=false", f"--temp-dir={short / 't'}",
                                       f"--dashboard-agent-listen-port={_free_port()}"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        said = []
        for line in head.stdout:
            said.append(line)
            if "Ray runtime started" in line:
                break
        else:
            pytest.fail("ray start --head did not start:\n" + "".join(said[-20:]))
        threading.Thread(target=head.stdout.read, daemon=True).start()  # a full pipe would stall the head
        spec = tmp_path / "spec.yaml"
        spec.write_text(SPEC)
        sweep = [sys.executable, "-m", "neds_slam.cli", "sweep", str(spec), "--ray", f"127.0.0.1:{port}", "--no-progress"]
        refused = subprocess.run(sweep + ["--out", str(tmp_path / "refused")], env={**base, "HOME": str(stranger)},
                                 capture_output=True, text=True, timeout=300, cwd=REPO)
        errors = [line for line in refused.stderr.splitlines() if line.startswith("neds-slam:")]
        assert refused.returncode == 2 and len(errors) == 1 and "ray get-auth-token" in errors[0], refused.stderr
        done = subprocess.run(sweep + ["--out", str(tmp_path / "out")], env=env, capture_output=True, text=True,
                              timeout=300, cwd=REPO)
        assert done.returncode == 0 and "sweep: 1/1 runs done, 0 failed" in done.stdout, done.stdout + done.stderr
    finally:
        head.terminate()  # --block: the head's processes end with it (never `ray stop`: it stops every cluster)
        head.wait(timeout=60)
        shutil.rmtree(short, ignore_errors=True)
