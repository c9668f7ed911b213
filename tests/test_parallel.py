"""`evpowertrain.parallel`: where parallel work runs (`place`, `open_executor`), in this process,
on a local cluster and on a real Dask cluster (a `dask scheduler` and two `dask worker`
processes, `dask_cluster.py`), and the faults of a cluster: a task's `EvptError`, a worker
killed mid-sweep, the scheduler gone."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest
from dask_cluster import (
    dask_cluster_fixture,  # noqa: F401 (the fixture `dask_cluster`)
    start_cluster,
)

from evpowertrain import parallel
from evpowertrain.errors import EvptError
from evpowertrain.optimisation.sweep import grid_axes, grid_size, sweep, sweep_in_chunks
from evpowertrain.parallel import Place, SchedulerGone, open_executor, place

#: The IWM-SA grid of the tests of results: 3600 designs, 0.1 s in this process.
POINTS = 60
#: The SM-SA grid of the fault tests: 27,000 designs in 225 chunks, a few seconds on the
#: cluster's two single-threaded workers, so that a fault lands mid-sweep.
FAULT_POINTS = 30
FAULT_CHUNK = 120
#: The longest a lost scheduler may take to become `SchedulerGone` (s).
GONE_WITHIN_S = 20.0

# Module-level tasks (workers import them by name: dask_cluster puts tests/ on their path).


def square_plus(i: int, k: int = 0) -> int:
    return i * i + k


def late_square(i: int, n: int) -> int:
    """i * i, the later the lower `i` (so the tasks finish in the reverse of their order)."""
    time.sleep(0.02 * (n - i))
    return i * i


def refuse(i: int) -> int:
    if i == 2:
        raise EvptError(f"chunk = {i} is not allowed: a chunk of this test's grid")
    return i


def divide(i: int) -> float:
    return 1 / (i - 1)


def both(result_a, result_b) -> None:
    """The two sweep results are identical, arrays and counts."""
    assert np.array_equal(result_a.x, result_b.x)
    assert np.array_equal(result_a.f, result_b.f)
    assert (result_a.evaluated, result_a.feasible) == (result_b.evaluated, result_b.feasible)
    assert result_a.x.shape[0] > 0


def one_line(error: BaseException) -> str:
    message = str(error)
    assert message and "\n" not in message and "Traceback" not in message, message
    return message


@pytest.fixture(scope="module")
def sm_problem(study):
    """The paper study's SM-SA problem, unladen: three variables."""
    from evpowertrain.optimisation.run import problem_for

    return problem_for(study, study.cases[0], "SM-SA")


@pytest.fixture(scope="module")
def serial_iwm(problem):
    return sweep(problem, POINTS)


@pytest.fixture(scope="module")
def serial_sm(sm_problem):
    return sweep(sm_problem, FAULT_POINTS)


@pytest.fixture(autouse=True)
def no_scheduler_env(monkeypatch):
    monkeypatch.delenv(parallel.SCHEDULER_ENV, raising=False)


# place(): the options, checked.


@pytest.mark.parametrize("workers", [0, -1, 1.5, 2.0, "2", True, False])
def test_place_refuses_bad_workers(workers):
    with pytest.raises(EvptError) as caught:
        place(workers=workers)
    assert one_line(caught.value).startswith("--workers = ")
    assert "a whole number >= 1" in str(caught.value)


def test_place_takes_good_options():
    assert place() == Place(None, None)
    assert place(workers=1) == Place(None, 1)
    assert place(workers=3) == Place(None, 3)
    assert place(scheduler=" tcp://10.0.0.5:8786 ") == Place("tcp://10.0.0.5:8786", None)
    assert place(scheduler="10.0.0.5:8786").scheduler == "10.0.0.5:8786"
    assert place(workers=1).label == "this process"
    assert place(workers=3).label == "a local cluster of 3 worker processes"
    assert place(scheduler="tcp://h:1").label == "the Dask cluster at tcp://h:1"


@pytest.mark.parametrize("workers", [1, 4])
def test_place_refuses_scheduler_and_workers(workers):
    with pytest.raises(EvptError) as caught:
        place(scheduler="tcp://10.0.0.5:8786", workers=workers)
    message = one_line(caught.value)
    assert f"--workers = {workers} and --scheduler = tcp://10.0.0.5:8786" in message


@pytest.mark.parametrize("address", ["localhost", "", "   ", "tcp//host"])
def test_place_refuses_a_bad_address(address):
    with pytest.raises(EvptError) as caught:
        place(scheduler=address)
    message = one_line(caught.value)
    assert message.startswith("--scheduler = ")
    assert "a Dask scheduler address" in message


def test_place_reads_the_environment(monkeypatch):
    monkeypatch.setenv(parallel.SCHEDULER_ENV, "tcp://10.0.0.7:8786")
    assert place() == Place("tcp://10.0.0.7:8786", None)
    # --scheduler wins over the environment.
    assert place(scheduler="tcp://10.0.0.8:1").scheduler == "tcp://10.0.0.8:1"
    # An explicit --workers wins over the environment; a default number of workers does not.
    assert place(workers=2) == Place(None, 2)
    assert place(default_workers=3) == Place("tcp://10.0.0.7:8786", None)
    monkeypatch.setenv(parallel.SCHEDULER_ENV, "nohost")
    with pytest.raises(EvptError) as caught:
        place()
    assert one_line(caught.value).startswith("EVPT_SCHEDULER = ")
    monkeypatch.setenv(parallel.SCHEDULER_ENV, "")  # set but empty: not set
    assert place() == Place(None, None)
    assert place(default_workers=3) == Place(None, 3)


# In this process.


def test_in_process_map_and_imap():
    with open_executor(place(workers=1)) as executor:
        assert not executor.distributed and executor.client is None
        assert executor.dashboard is None
        assert executor.share([1, 2]) == [1, 2]  # the value itself
        assert executor.map(square_plus, [(i,) for i in range(6)], 10) == [
            i * i + 10 for i in range(6)
        ]
        assert list(executor.imap(square_plus, [(3,), (1,), (2,)])) == [(0, 9), (1, 1), (2, 4)]
        assert executor.map(square_plus, []) == []


def test_in_process_needs_no_cluster(monkeypatch):
    """One worker, or a job of one task without a scheduler: no distributed Client, no
    LocalCluster, no process started."""
    import multiprocessing

    import distributed

    def refused(*args, **kwargs):
        raise AssertionError("a Dask Client or cluster was created")

    monkeypatch.setattr(distributed, "Client", refused)
    monkeypatch.setattr(distributed, "LocalCluster", refused)
    before = set(multiprocessing.active_children())
    for where, tasks in ((place(workers=1), None), (place(workers=4), 1), (place(), 1)):
        with open_executor(where, tasks) as executor:
            assert executor.client is None, where
            assert executor.map(square_plus, [(2,)]) == [4]
    assert set(multiprocessing.active_children()) == before


def test_in_process_sweep_in_chunks(problem, serial_iwm):
    axes = grid_axes(problem.space, POINTS)
    with open_executor(place(workers=1)) as executor:
        both(sweep_in_chunks(problem, axes, executor, 1000), serial_iwm)


# Through the real cluster (the `dask_cluster` fixture).


def test_cluster_map_keeps_the_order(dask_cluster):
    n = 8
    with open_executor(place(scheduler=dask_cluster.address)) as executor:
        assert executor.distributed and executor.slots == 2
        items = [(i, n) for i in range(n)]
        assert executor.map(late_square, items) == [i * i for i in range(n)]
        seen = list(executor.imap(late_square, items, window=3))
        assert sorted(seen) == [(i, i * i) for i in range(n)]
        shared = executor.share(5)
        assert executor.map(square_plus, [(i,) for i in range(4)], shared) == [5, 6, 9, 14]


def test_cluster_sweep_is_the_serial_sweep(dask_cluster, problem, serial_iwm):
    axes = grid_axes(problem.space, POINTS)
    total = grid_size(axes)
    with open_executor(place(scheduler=dask_cluster.address)) as executor:
        results = {size: sweep_in_chunks(problem, axes, executor, size) for size in (97, 500)}
        results[total] = sweep_in_chunks(problem, axes, executor, total)  # one chunk
    for result in results.values():
        both(result, serial_iwm)
        assert result.evaluated == total


def test_cluster_task_error_is_the_users_line(dask_cluster):
    with open_executor(place(scheduler=dask_cluster.address)) as executor:
        with pytest.raises(EvptError) as caught:
            executor.map(refuse, [(i,) for i in range(4)])
        assert type(caught.value) is EvptError
        assert one_line(caught.value) == ("chunk = 2 is not allowed: a chunk of this test's grid")
        # Anything else is a bug: its own error, with its traceback.
        with pytest.raises(ZeroDivisionError):
            executor.map(divide, [(i,) for i in range(3)])
        # The executor still works after a failed job.
        assert executor.map(square_plus, [(3,)]) == [9]


def test_cluster_sweep_error_is_the_users_line(dask_cluster, problem, sm_problem):
    """`evaluate_chunk` refusing its input on a worker (the three-variable grid of SM-SA for
    the two-variable IWM-SA problem) raises the same one-line error as in this process."""
    axes = grid_axes(sm_problem.space, 4)
    with open_executor(place(workers=1)) as executor, pytest.raises(EvptError) as here:
        sweep_in_chunks(problem, axes, executor, 20)
    with (
        open_executor(place(scheduler=dask_cluster.address)) as executor,
        pytest.raises(EvptError) as there,
    ):
        sweep_in_chunks(problem, axes, executor, 20)
    assert one_line(here.value).startswith("x = '3 columns' is not allowed")
    assert type(there.value) is type(here.value)
    assert one_line(there.value) == one_line(here.value)


def test_local_cluster_sweep_is_the_serial_sweep(problem, serial_iwm):
    axes = grid_axes(problem.space, POINTS)
    with open_executor(place(workers=2)) as executor:
        assert executor.distributed and executor.slots == 2
        both(sweep_in_chunks(problem, axes, executor, 300), serial_iwm)
        assert executor.map(late_square, [(i, 4) for i in range(4)]) == [0, 1, 4, 9]


def test_killed_worker_leaves_the_front_as_it_is(dask_cluster, sm_problem, serial_sm):
    """SIGKILL one worker process a few chunks into a sweep: the scheduler runs its tasks
    again elsewhere, the front is the serial one."""
    axes = grid_axes(sm_problem.space, FAULT_POINTS)
    pids = dask_cluster.worker_pids()
    assert len(pids) == 2
    killed: list[int] = []
    after_kill = [0]

    def on_chunk(chunk, done, total):
        if killed:
            after_kill[0] += 1
        elif done >= 5 * FAULT_CHUNK:
            killed.append(dask_cluster.kill_worker(next(iter(pids.values()))))

    with open_executor(place(scheduler=dask_cluster.address)) as executor:
        result = sweep_in_chunks(sm_problem, axes, executor, FAULT_CHUNK, on_chunk=on_chunk)
    both(result, serial_sm)
    assert result.evaluated == grid_size(axes)
    assert killed and after_kill[0] > 10, (killed, after_kill)  # the kill was mid-sweep
    # The nanny started a new worker process in place of the killed one.
    dask_cluster.wait_for_workers(2)
    assert killed[0] not in dask_cluster.worker_pids().values()


# Faults of the scheduler.


def test_unreachable_scheduler_is_one_line(monkeypatch):
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT_S", 1.0)
    started = time.monotonic()
    with pytest.raises(SchedulerGone) as caught, open_executor(place(f"tcp://127.0.0.1:{port}")):
        pass
    assert time.monotonic() - started < 15
    message = one_line(caught.value)
    assert message.startswith(f"the Dask cluster at tcp://127.0.0.1:{port}: the Dask scheduler")
    assert isinstance(caught.value, EvptError)


def test_scheduler_gone_mid_sweep_is_one_line(tmp_path, sm_problem):
    """SIGKILL the scheduler (of a cluster of this test's own) a few chunks into a sweep:
    `SchedulerGone`, an `EvptError` of one line, within `GONE_WITHIN_S`."""
    axes = grid_axes(sm_problem.space, FAULT_POINTS)
    with start_cluster(tmp_path / "cluster") as cluster:
        killed_at: list[float] = []

        def on_chunk(chunk, done, total):
            if not killed_at and done >= 5 * FAULT_CHUNK:
                cluster.kill_scheduler()
                killed_at.append(time.monotonic())

        with (
            pytest.raises(SchedulerGone) as caught,
            open_executor(place(scheduler=cluster.address)) as executor,
        ):
            try:
                sweep_in_chunks(sm_problem, axes, executor, FAULT_CHUNK, on_chunk=on_chunk)
            finally:
                raised_after = time.monotonic() - killed_at[0]
        gone_after = time.monotonic() - killed_at[0]
    assert isinstance(caught.value, EvptError)
    message = one_line(caught.value)
    assert message.startswith(f"the Dask cluster at {cluster.address}: the Dask scheduler")
    assert "--resume" in message
    print(f"scheduler killed: raised after {raised_after:.2f} s, out after {gone_after:.2f} s")
    assert gone_after < GONE_WITHIN_S, (raised_after, gone_after)


@pytest.fixture
def quick_reconnect(monkeypatch):
    """The client's timeout (`CONNECT_TIMEOUT_S`, also how long a client that lost its
    scheduler tries to reconnect before it closes) at 1 s instead of 10."""
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT_S", 1.0)


def test_scheduler_gone_before_a_job_is_one_line(tmp_path, quick_reconnect):
    """The scheduler lost between two jobs of one executor: the next job waits out the
    client's reconnection (`CONNECT_TIMEOUT_S`), then `SchedulerGone`."""
    with (
        start_cluster(tmp_path / "cluster") as cluster,
        pytest.raises(SchedulerGone) as caught,
        open_executor(place(scheduler=cluster.address)) as executor,
    ):
        assert executor.map(square_plus, [(2,)]) == [4]
        cluster.kill_scheduler()
        time.sleep(0.2)  # the client is reconnecting
        started = time.monotonic()
        try:
            executor.map(square_plus, [(3,)])
        finally:
            waited = time.monotonic() - started
    assert waited < 1.0 + 5.0, waited
    assert one_line(caught.value).startswith(f"the Dask cluster at {cluster.address}: ")


def test_scheduler_gone_long_before_a_job_is_one_line(tmp_path, quick_reconnect):
    """The scheduler lost long enough before the next job that the client has closed."""
    with (
        start_cluster(tmp_path / "cluster") as cluster,
        open_executor(place(scheduler=cluster.address)) as executor,
    ):
        assert executor.map(square_plus, [(2,)]) == [4]
        cluster.kill_scheduler()
        time.sleep(3.0)  # past the client's reconnection: it has closed
        try:
            executor.map(square_plus, [(3,)])
        except SchedulerGone as gone:
            one_line(gone)
        except Exception as other:
            raise AssertionError(f"not SchedulerGone: {type(other).__name__}") from other
        else:
            raise AssertionError("no error")


@pytest.mark.slow
def test_hung_scheduler_is_one_line(tmp_path, quick_reconnect):
    """SIGSTOP the scheduler mid-job: `SchedulerGone` within `GONE_WITHIN_S` (the job runs in
    a thread, so that a hang fails the test instead of hanging it)."""
    import signal
    import threading

    outcome: list[BaseException | None] = []
    with (
        start_cluster(tmp_path / "cluster") as cluster,
        open_executor(place(scheduler=cluster.address)) as executor,
    ):
        assert executor.map(square_plus, [(2,)]) == [4]

        def job():
            try:
                executor.map(late_square, [(i, 200) for i in range(200)])
                outcome.append(None)
            except BaseException as exc:  # handed to the test's thread
                outcome.append(exc)

        runner = threading.Thread(target=job, daemon=True)
        runner.start()
        time.sleep(1.0)
        os.killpg(cluster.scheduler.pid, signal.SIGSTOP)
        runner.join(GONE_WITHIN_S)
        hung = runner.is_alive()
        cluster.kill_scheduler()  # SIGKILL ends a stopped process too, and frees the job
        runner.join(GONE_WITHIN_S)
    assert not hung, f"the job still waited {GONE_WITHIN_S:.0f} s after the scheduler hung"
    assert outcome and isinstance(outcome[0], SchedulerGone), outcome
