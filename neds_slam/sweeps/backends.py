"""Where the runs of a sweep execute: local worker processes, or tasks on a Ray cluster.

Both hand back concurrent.futures.Future objects of worker.run_one's result, so the sweep's loop is the
same for either. Ray is optional (the `ray` extra); nothing else imports it.
"""

from __future__ import annotations

import os
from concurrent.futures import Future

from neds_slam.common.errors import UserError
from neds_slam.sweeps.plan import SweepRun
from neds_slam.sweeps.processes import worker_pool
from neds_slam.sweeps.worker import run_one


class LocalBackend:
    """`workers` processes on this machine (spawned: each its own torch and Warp), each run on one device:
    with several GPUs visible, the least busy one (round-robin as runs start), else the given device."""

    def __init__(self, workers: int, device: str):
        if workers < 1:
            raise UserError(f"--workers: must be >= 1, got {workers}")
        self.workers = workers
        self.devices = _local_devices(device)
        self.busy = {d: 0 for d in self.devices}
        self.threads = max(1, (os.cpu_count() or 1) // workers)
        self.pool = worker_pool(workers)  # they die with the sweep, even a SIGKILLed one

    @property
    def slots(self) -> int:
        return self.workers

    def describe(self) -> str:
        return f"{self.workers} local worker(s) on {', '.join(self.devices)}, {self.threads} CPU thread(s) each"

    def submit(self, run: SweepRun, out: str) -> Future:
        device = min(self.devices, key=lambda d: self.busy[d])
        self.busy[device] += 1
        future = self.pool.submit(run_one, run, out, device, self.threads)
        future.add_done_callback(lambda _: self.busy.__setitem__(device, self.busy[device] - 1))
        return future

    def shutdown(self, cancel: bool = False) -> None:
        self.pool.shutdown(wait=not cancel, cancel_futures=cancel)


def _local_devices(device: str) -> list[str]:
    """The devices local runs use: every visible GPU for 'cuda' (or none given, when CUDA exists), else the
    one named."""
    import torch

    if device in (None, "", "cuda") and torch.cuda.is_available():
        return [f"cuda:{i}" for i in range(torch.cuda.device_count())]
    return [device or "cpu"]


class RayBackend:
    """Each run a Ray task on an existing cluster (`address`: 'auto' finds the local one, or
    'ray://host:port'), asking for one GPU where the cluster has GPUs, else `cpus_per_run` CPUs. Run
    folders are written by the workers at the sweep's paths: on several machines the output folder (and
    the datasets) must be on a file system they all see at the same path."""

    def __init__(self, address: str, cpus_per_run: int = 1, init_kwargs: dict | None = None):
        try:
            import ray
        except ImportError:
            raise UserError("--ray: the ray package is not installed (pip install 'wsplat-neds-slam[ray]')") from None
        self.ray = ray
        if not ray.is_initialized():
            unreachable = unreachable_address_problem(address)
            if unreachable:  # ray.init retries an address nothing listens on for many minutes, in silence
                raise UserError(unreachable)
            try:
                ray.init(address=address, **(init_kwargs or {}))
            except (ConnectionError, RuntimeError, ValueError) as error:
                raise UserError(ray_connect_problem(address, error)) from None
        resources = ray.cluster_resources()
        self.gpus = int(resources.get("GPU", 0))
        self.cpus_per_run = max(1, cpus_per_run)
        options = dict(num_gpus=1) if self.gpus else dict(num_cpus=self.cpus_per_run)
        self.task = ray.remote(**options)(_ray_run_one)
        self.total_cpus = int(resources.get("CPU", 1))

    @property
    def slots(self) -> int:
        """Runs in flight at once: what the cluster can hold (more would only queue inside Ray)."""
        return max(1, self.gpus or self.total_cpus // self.cpus_per_run)

    def describe(self) -> str:
        asks = "1 GPU" if self.gpus else f"{self.cpus_per_run} CPU(s)"
        return f"Ray cluster with {self.total_cpus} CPUs and {self.gpus} GPUs, each run asking for {asks}"

    def submit(self, run: SweepRun, out: str) -> Future:
        return self.task.remote(run, out, self.cpus_per_run).future()

    def shutdown(self, cancel: bool = False) -> None:
        pass  # the cluster is the user's: it is left running


#: How long `--ray HOST:PORT` waits for a TCP connection before saying nothing answers there.
CONNECT_TIMEOUT_S = 10.0


def unreachable_address_problem(address: str, timeout_s: float = CONNECT_TIMEOUT_S) -> str | None:
    """The one line for a `--ray` address ('HOST:PORT' or 'ray://HOST:PORT') where nothing accepts a TCP
    connection within `timeout_s`, or None when something does (or the address is 'auto', found by Ray)."""
    import socket

    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    if address == "auto" or not host or not port.isdigit():
        return None
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            return None
    except OSError as error:
        reason = "timed out" if isinstance(error, TimeoutError) else (error.strerror or str(error))
        return (f"--ray {address}: nothing answers there ({reason}); start the cluster on that machine "
                "(docs/sweeps.md: ray start --head ...) or give its address")


#: What Ray's errors say when the cluster and this machine disagree on authentication (Ray >= 2.52 has
#: tokens; 2.61, what the `ray` extra installs, starts every cluster with them).
AUTHENTICATION_WORDS = ("authentication", "auth token", "invalidauthtoken", "unauthenticated")


def ray_connect_problem(address: str, error: BaseException) -> str:
    """The one line `--ray ADDRESS` prints when `ray.init` fails with `error`: the fix for authentication
    (a missing or wrong token, or mismatched RAY_AUTH_MODE), else how to start a cluster."""
    text = str(error)
    first = (text.splitlines() or [type(error).__name__])[0]
    if type(error).__name__ == "AuthenticationError" or any(word in text.lower() for word in AUTHENTICATION_WORDS):
        return (f"--ray {address}: the Ray cluster refused the connection: this machine has no authentication "
                "token or not the cluster's (Ray 2.61 starts clusters with token authentication); copy the "
                "token that `ray get-auth-token` prints on the head machine to ~/.ray/auth_token here, or set "
                "RAY_AUTH_TOKEN to it (docs/sweeps.md, \"On a Ray cluster\")")
    return f"--ray {address}: no Ray cluster could be reached ({first}); start one with `ray start --head` (docs/sweeps.md)"


def _ray_run_one(run: SweepRun, out: str, threads: int) -> dict:
    """worker.run_one inside a Ray task: on the GPU Ray assigned (CUDA_VISIBLE_DEVICES names it), else the CPU."""
    import ray

    device = "cuda:0" if ray.get_gpu_ids() else "cpu"
    return run_one(run, out, device, threads)
