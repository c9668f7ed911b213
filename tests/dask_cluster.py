"""A real Dask cluster for the tests of `evpowertrain.parallel`: a `dask scheduler` process and
`dask worker` processes on 127.0.0.1, started with the `dask` executable of this interpreter's
environment. Imported by a test module as the other helper modules are (tests/ is on sys.path):

    from dask_cluster import (
        dask_cluster_fixture,  # noqa: F401 (the fixture `dask_cluster`)
        start_cluster,
    )

- `dask_cluster` (module scope): a running `DaskCluster` of two workers, one Dask thread and
  one numba thread (NUMBA_NUM_THREADS=1) each, shared by a module's tests.
- `start_cluster(folder, workers=2)`: the same as a context manager, for a test that needs a
  cluster of its own (e.g. one whose scheduler it kills).

A `DaskCluster` has `address` (`tcp://127.0.0.1:PORT`), `worker_pids()` (worker address ->
pid of the worker process, asked of each worker), `kill_worker()` (SIGKILL to one worker
process), `kill_scheduler()` and `wait_for_workers(n)`. Each `dask worker` command runs its
worker under a nanny (the default), which starts a new worker process when its worker dies: a
killed worker comes back within a second or so, under a new pid and address. That is fine (a real
cluster's nannies do the same); `wait_for_workers` waits for it.

Every process is started in a session of its own and its whole process group is ended (SIGTERM,
then SIGKILL) when the context exits, whatever happens in the test. Should the test process
itself be killed (SIGKILL, SIGTERM: no `finally` runs), the kernel kills the scheduler and the
nannies with it (Linux: `PRELUDE`, a parent-death signal), the nannies' workers follow, and as a
last resort the scheduler stops after `IDLE_TIMEOUT` without tasks and the workers
`DEATH_TIMEOUT` after they lose it. Every address, the HTTP servers' too, is on 127.0.0.1.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

#: The `dask` command of the environment running the tests.
DASK = Path(sys.executable).parent / "dask"
HOST = "127.0.0.1"
#: How long the scheduler and its workers get to come up (s).
START_TIMEOUT_S = 60.0
#: How long a process gets to end on SIGTERM before SIGKILL (s).
STOP_TIMEOUT_S = 5.0
#: Safety nets for a test process killed before it could clean up.
IDLE_TIMEOUT = "15 minutes"
DEATH_TIMEOUT = "60s"
TESTS = Path(__file__).resolve().parent


@dataclass
class DaskCluster:
    """A scheduler and workers started by `start_cluster`; see the module's docstring."""

    address: str
    folder: Path
    scheduler: subprocess.Popen
    workers: list[subprocess.Popen]  # the `dask worker` commands (nannies)
    client: Any = field(default=None, repr=False)  # a distributed.Client of the helper's own

    def worker_pids(self) -> dict[str, int]:
        """Worker address -> pid of its worker process (not its nanny), of the workers the
        scheduler has now (asked of each worker: `scheduler_info()` has no pid)."""
        return dict(sorted(self.client.run(os.getpid).items()))

    def kill_worker(self, pid: int | None = None) -> int:
        """SIGKILL one worker process (`pid`, default: the first of `worker_pids()`); its nanny
        starts a new one. Returns the pid killed."""
        if pid is None:
            pid = next(iter(self.worker_pids().values()))
        os.kill(pid, signal.SIGKILL)
        return pid

    def kill_scheduler(self) -> None:
        """SIGKILL the scheduler's process group."""
        _signal_group(self.scheduler, signal.SIGKILL)

    def wait_for_workers(self, n: int, timeout: float = START_TIMEOUT_S) -> None:
        """Wait until the scheduler has `n` workers (e.g. after a kill, for the nanny's new
        worker)."""
        self.client.wait_for_workers(n, timeout=timeout)

    def stderr(self) -> str:
        """The processes' stderr so far (for a failing test's message)."""
        return _logs(self.folder)


def _signal_group(proc: subprocess.Popen, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, sig)


def _stop(procs: list[subprocess.Popen]) -> None:
    """End each process's group: SIGTERM, then SIGKILL whatever is left (the nanny's worker
    child included, which is in its group)."""
    for proc in procs:
        _signal_group(proc, signal.SIGTERM)
    deadline = time.monotonic() + STOP_TIMEOUT_S
    for proc in procs:
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
    for proc in procs:
        _signal_group(proc, signal.SIGKILL)  # the group's other members, even if proc is gone
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(timeout=STOP_TIMEOUT_S)


def _logs(folder: Path, tail: int = 4000) -> str:
    parts = []
    for log in sorted(folder.glob("*.log")):
        text = log.read_text(errors="replace")
        parts.append(f"--- {log.name} ---\n{text[-tail:]}")
    return "\n".join(parts)


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["NUMBA_NUM_THREADS"] = "1"
    env.pop("EVPT_SCHEDULER", None)
    # Workers import the test modules' module-level tasks by name.
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(TESTS), env.get("PYTHONPATH", "")) if p)
    return env


#: Run as `python -c PRELUDE PARENT_PID COMMAND ARGS...`: on Linux, asks for SIGKILL when the
#: parent (the test process) dies, then becomes COMMAND (exec keeps the request), so that not even
#: a test process killed outright leaves a scheduler or a nanny behind. (Not `preexec_fn`,
#: which is unsafe in a process with threads, as a test process with a Dask client is.)
PRELUDE = """
import os, signal, sys
if sys.platform.startswith("linux"):
    import ctypes
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    if os.getppid() != int(sys.argv[1]):  # the parent died before the request
        sys.exit(1)
os.execv(sys.argv[2], sys.argv[2:])
"""


def _spawn(args: list[str], folder: Path, name: str) -> subprocess.Popen:
    log = open(folder / f"{name}.log", "wb")  # noqa: SIM115 (closed below; the child keeps it)
    try:
        return subprocess.Popen(
            [sys.executable, "-c", PRELUDE, str(os.getpid()), str(DASK), *args],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            env=_env(),
            cwd=folder,
            start_new_session=True,  # its own process group, for killpg
        )
    finally:
        log.close()


@contextlib.contextmanager
def start_cluster(
    folder: Path, workers: int = 2, timeout: float = START_TIMEOUT_S
) -> Iterator[DaskCluster]:
    """A scheduler and `workers` single-threaded worker processes on 127.0.0.1 (their files
    and logs in `folder`), up within `timeout` seconds (else the test fails with their logs),
    all ended when the context exits."""
    from distributed import Client

    folder.mkdir(parents=True, exist_ok=True)
    scheduler_file = folder / "scheduler.json"
    procs: list[subprocess.Popen] = []
    client = None
    try:
        scheduler = _spawn(
            [
                "scheduler",
                "--host",
                HOST,
                "--port",
                "0",
                "--no-dashboard",
                # Its HTTP server (health, metrics) runs even without a dashboard, by default
                # on every interface at port 8787: keep it on 127.0.0.1, at a free port.
                "--dashboard-address",
                f"{HOST}:0",
                "--scheduler-file",
                str(scheduler_file),
                "--idle-timeout",
                IDLE_TIMEOUT,
            ],
            folder,
            "scheduler",
        )
        procs.append(scheduler)
        deadline = time.monotonic() + timeout
        address = None
        while address is None:
            if scheduler.poll() is not None:
                pytest.fail(f"dask scheduler exited ({scheduler.returncode}):\n{_logs(folder)}")
            if time.monotonic() > deadline:
                pytest.fail(f"dask scheduler not up in {timeout:.0f} s:\n{_logs(folder)}")
            with contextlib.suppress(OSError, ValueError, KeyError):
                address = json.loads(scheduler_file.read_text())["address"]
            if address is None:
                time.sleep(0.05)
        assert address.startswith(f"tcp://{HOST}:"), address
        started = []
        for i in range(workers):
            started.append(
                _spawn(
                    [
                        "worker",
                        address,
                        "--host",
                        HOST,
                        "--nworkers",
                        "1",
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                        # The worker's HTTP server (health, metrics) runs even without a
                        # dashboard, by default on every interface: keep it on 127.0.0.1.
                        "--dashboard-address",
                        f"{HOST}:0",
                        "--name",
                        f"w{i}",
                        "--local-directory",
                        str(folder / f"w{i}"),
                        "--death-timeout",
                        DEATH_TIMEOUT,
                    ],
                    folder,
                    f"worker-{i}",
                )
            )
            procs.append(started[-1])
        client = Client(
            address, timeout=max(1.0, deadline - time.monotonic()), set_as_default=False
        )
        while len(client.scheduler_info(n_workers=-1)["workers"]) < workers:
            gone = [p for p in started if p.poll() is not None]
            if gone:
                pytest.fail(f"a dask worker exited ({gone[0].returncode}):\n{_logs(folder)}")
            if time.monotonic() > deadline:
                pytest.fail(f"{workers} dask workers not up in {timeout:.0f} s:\n{_logs(folder)}")
            time.sleep(0.1)
        yield DaskCluster(address, folder, scheduler, started, client)
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=5)
        _stop(procs)


@pytest.fixture(scope="module", name="dask_cluster")
def dask_cluster_fixture(tmp_path_factory) -> Iterator[DaskCluster]:
    """A scheduler and two single-threaded workers on 127.0.0.1, one per test module."""
    with start_cluster(tmp_path_factory.mktemp("dask-cluster")) as cluster:
        yield cluster
