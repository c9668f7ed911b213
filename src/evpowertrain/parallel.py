"""Where parallel work runs: in this process, on a local Dask cluster of worker processes, or on
a Dask cluster anywhere (`dask.distributed`, at a scheduler address).

Every parallel job of the tool (a sweep's chunks, a study's runs, the fleet validation's
configurations, the fixed-power study's topologies) is a list of tasks, each a module-level
function of picklable arguments, handed to `Executor.map` or `Executor.imap`. The same tasks give
the same results wherever they run: each task computes its own designs alone, and the caller
puts results together in the tasks' order, never in the order they finish.

- `Place`: what the user asked for (`--scheduler ADDRESS` or `EVPT_SCHEDULER`, `--workers N`),
  checked; `open_executor(place, tasks)` turns it into an `Executor` for the job.
- In this process (`--workers 1`, or a job of one task): tasks run one after another, the
  engine on all of numba's threads.
- A local cluster (`--workers N`, N > 1): N spawned worker processes, one Dask thread each, the
  engine's threads shared out among them (cores // N each).
- A cluster at `--scheduler`: its workers as they are. Start them with one Dask thread each
  (`dask worker ADDRESS --nworkers N --nthreads 1`); each task runs the engine on
  `EVPT_ENGINE_THREADS` threads of its worker's machine (default 1).

Workers load the engine once (a worker plugin runs the caller's `setup`, e.g. compiling or
loading the numba kernels from their cache) and get large shared inputs once (`share`, a
broadcast scatter), not with every task. Faults: a worker lost mid-task has its task run again
elsewhere by the scheduler (the result is the same); a scheduler that goes away is one line
(`SchedulerGone`, an `EvptError`); a task that raises `EvptError` raises it here, the user's
one-line message, not a remote traceback.
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import math
import os
import queue
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from evpowertrain.errors import EvptError, invalid

SCHEDULER_ENV = "EVPT_SCHEDULER"  # a scheduler address, as --scheduler
ENGINE_THREADS_ENV = "EVPT_ENGINE_THREADS"  # engine threads per task on a cluster's worker
CONNECT_TIMEOUT_S = 10.0  # to reach a scheduler
POLL_S = 0.02  # between looks at a cluster's finished tasks and messages
WORKER_WAIT_S = 120.0  # for a cluster's first worker to join
SLOTS_EVERY_S = 2.0  # between looks at a cluster's workers (they may join or leave)
PING_S = 5.0  # with no task finished for this long, check the scheduler still answers


class SchedulerGone(EvptError):
    """The Dask scheduler could not be reached, or went away during the job."""


class TaskCancelled(Exception):
    """Raised in a task whose job is no longer wanted (its client has gone): it stops at its
    next message, writing nothing more."""


class Channel:
    """The sending end of `Executor.channel` on a cluster (picklable: it names a topic)."""

    def __init__(self, topic: str):
        self.topic = topic

    def send(self, *item: Any) -> None:
        """In a task: send `item` to the channel's handler; stop (`TaskCancelled`) if the
        task is no longer wanted."""
        from distributed import get_worker
        from distributed.worker import thread_state

        worker = get_worker()
        key = getattr(thread_state, "key", None)
        state = worker.state.tasks.get(key) if key is not None else None
        if state is not None and state.state in ("cancelled", "released", "forgotten"):
            raise TaskCancelled(key)
        worker.log_event(self.topic, list(item))


class _DirectChannel:
    """`Executor.channel` in this process: the handler itself."""

    def __init__(self, handler: Callable[..., None]):
        self.send = handler


@dataclass(frozen=True)
class Place:
    """Where a job runs: the address of a running Dask scheduler (`scheduler`), or else `workers`
    processes on this machine (1: in this process; None: as many as the machine has cores)."""

    scheduler: str | None = None
    workers: int | None = None

    @property
    def label(self) -> str:
        if self.scheduler:
            return f"the Dask cluster at {self.scheduler}"
        n = self.workers or cores()
        return "this process" if n == 1 else f"a local cluster of {n} worker processes"


def place(
    scheduler: str | None = None, workers: int | None = None, default_workers: int | None = None
) -> Place:
    """The checked `Place` of the options `--scheduler` and `--workers`: a scheduler given, or
    else (no --workers either) the `EVPT_SCHEDULER` environment variable's, if set; else
    `workers` processes (default `default_workers`; None: as many as the cores). Both options
    given is refused, as is a scheduler address that is not one."""
    field = "--scheduler"
    if scheduler is None and workers is None:
        scheduler = os.environ.get(SCHEDULER_ENV) or None
        field = SCHEDULER_ENV
    for name, value in (("--workers", workers), ("default workers", default_workers)):
        if value is not None and (
            isinstance(value, bool) or not isinstance(value, int) or value < 1
        ):
            raise invalid(name, value, "a whole number >= 1 (1: in this process)")
    if workers is not None and scheduler is not None:
        raise EvptError(
            f"--workers = {workers} and --scheduler = {scheduler} do not go together: the "
            "cluster at the scheduler has its own workers"
        )
    if scheduler is not None:
        scheduler = scheduler.strip()
        if "://" not in scheduler and ":" not in scheduler:
            raise invalid(field, scheduler, "a Dask scheduler address, e.g. tcp://10.0.0.5:8786")
        return Place(scheduler, None)
    return Place(None, workers if workers is not None else default_workers)


def cores() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS, Windows
        return max(1, os.cpu_count() or 1)


class Executor:
    """Runs tasks in this process (`client` None) or through a Dask `client`. Build it with
    `open_executor`."""

    def __init__(self, where: Place, client: Any = None, slots: int = 1, threads: int = 1):
        self.place = where
        self.client = client
        self._slots, self._slots_at = slots, time.monotonic()  # tasks that run at once
        self.threads = threads  # engine threads of each task on a local cluster's worker
        self._shared: list[Any] = []
        self._handlers: dict[str, Callable[..., None]] = {}
        self._inbox: queue.Queue = queue.Queue()

    @property
    def distributed(self) -> bool:
        return self.client is not None

    @property
    def slots(self) -> int:
        """The tasks the cluster runs at once (its workers' threads, looked at again every
        `SLOTS_EVERY_S`: workers may join a cluster or leave it during a job); 1 here."""
        if self.client is not None and time.monotonic() - self._slots_at > SLOTS_EVERY_S:
            self._slots, self._slots_at = _slots(self.client, self.place), time.monotonic()
        return self._slots

    @property
    def dashboard(self) -> str | None:
        """The address of the cluster's dashboard, if its scheduler serves one (bokeh
        installed where the scheduler runs)."""
        if self.client is None or (self.place.scheduler is None and not _has_dashboard()):
            return None  # (a local scheduler without bokeh serves no dashboard)
        with contextlib.suppress(Exception):
            services = self.client.scheduler_info().get("services", {})
            if "dashboard" in services:
                return str(self.client.dashboard_link)
        return None

    def share(self, value: Any) -> Any:
        """`value` as a task argument that every worker receives once (a broadcast scatter),
        not once per task; in this process, `value` itself."""
        if self.client is None:
            return value
        with _scheduler_errors(self.place):
            [future] = self.client.scatter([value], broadcast=True, hash=False)
        self._shared.append(future)
        return future

    def imap(
        self,
        task: Callable[..., Any],
        items: Sequence[tuple],
        *shared: Any,
        window: int | None = None,
    ) -> Iterator[tuple[int, Any]]:
        """`(i, task(*items[i], *shared))` for every item, as each finishes (in this process:
        in order). At most `window` tasks (default: 4 per slot) are out on the cluster at once,
        so that the client holds a bounded number of results whatever the job's size."""
        if self.client is None:
            for i, item in enumerate(items):
                yield i, task(*item, *shared)
            return
        try:
            yield from self._imap_dask(task, items, shared, window)
        except _HandlerError as wrapped:  # a handler's own error, as it is
            raise wrapped.error from None

    def map(self, task: Callable[..., Any], items: Sequence[tuple], *shared: Any) -> list[Any]:
        """`task(*item, *shared)` for every item, the results in the items' order."""
        results: list[Any] = [None] * len(items)
        for i, value in self.imap(task, items, *shared, window=max(len(items), 1)):
            results[i] = value
        return results

    def _imap_dask(self, task, items, shared, window) -> Iterator[tuple[int, Any]]:
        from distributed import as_completed

        name = getattr(task, "__name__", "task")
        token = uuid.uuid4().hex[:12]
        pending = iter(enumerate(items))
        index_of: dict[Any, int] = {}
        out: dict[Any, Any] = {}  # the futures handed out and not yet done

        def submit(i: int, item: tuple):
            future = self.client.submit(
                _run_task,
                task,
                self.threads,
                *item,
                *shared,
                key=f"evpt-{name}-{token}-{i}",
                pure=False,
            )
            index_of[future.key] = i
            out[future.key] = future
            return future

        failed = None  # a task's own error, raised outside the scheduler's error handling

        def room() -> int:  # tasks to hand out now: `window`, or 4 a slot as workers come
            return (window or 4 * self.slots) - len(index_of)

        with _scheduler_errors(self.place):
            first = [submit(i, it) for i, it in itertools.islice(pending, room())]
            done = as_completed(first, loop=self.client.loop)
            heard = time.monotonic()
            while failed is None and not done.is_empty():
                self._deliver()
                if not done.has_ready():
                    time.sleep(POLL_S)
                    if time.monotonic() - heard > PING_S:  # a hung scheduler: not for ever
                        self.client.sync(
                            self.client.scheduler.identity, callback_timeout=CONNECT_TIMEOUT_S
                        )
                        heard = time.monotonic()
                    continue
                heard = time.monotonic()
                for future in done.next_batch(block=False):
                    i = index_of.pop(future.key)
                    out.pop(future.key, None)
                    if future.status == "error":
                        failed = future.exception()
                        for other in out.values():  # the job is over: no work left running
                            other.cancel()
                        break
                    value = future.result()
                    future.release()
                    for nxt in itertools.islice(pending, max(room(), 0)):
                        done.add(submit(*nxt))
                    self._deliver()
                    yield i, value
            self._deliver()
        if failed is not None:
            _raise_remote(failed)

    def channel(self, handler: Callable[..., None]) -> Channel | _DirectChannel:
        """A channel for tasks to send messages to `handler` here (progress, checkpoints):
        `channel.send(*item)` in a task calls `handler(*item)` in this thread, while
        `map`/`imap` wait (in this process: at once). Items must be plain values (numbers,
        text, bytes, lists, dicts), as they travel through the scheduler."""
        if self.client is None:
            return _DirectChannel(handler)
        topic = f"evpt-channel-{uuid.uuid4().hex[:12]}"
        self._handlers[topic] = handler
        with _scheduler_errors(self.place):
            self.client.subscribe_topic(topic, lambda event: self._inbox.put((topic, event)))
        return Channel(topic)

    def _deliver(self) -> None:
        """Hand the messages received so far to their channels' handlers, in order."""
        while True:
            try:
                topic, event = self._inbox.get_nowait()
            except queue.Empty:
                return
            _, item = event
            try:
                self._handlers[topic](*item)
            except BaseException as exc:  # not taken for the scheduler's (an OSError, say)
                raise _HandlerError(exc) from exc

    def close(self) -> None:
        for topic in self._handlers:
            with contextlib.suppress(Exception):
                self.client.unsubscribe_topic(topic)
                # the scheduler keeps a topic's last events (checkpoints, ~100 kB each)
                self.client.run_on_scheduler(_forget_topic, topic)
        self._handlers.clear()
        for future in self._shared:
            with contextlib.suppress(Exception):
                future.release()
        self._shared.clear()


class _HandlerError(Exception):
    """A channel handler's error, carried past the scheduler's error handling."""

    def __init__(self, error: BaseException):
        super().__init__(str(error))
        self.error = error


def _forget_topic(topic: str, dask_scheduler=None) -> None:
    """On the scheduler: drop the events kept of `topic` (distributed's broker, not a public
    API: a version without it keeps them, which costs memory, nothing else)."""
    broker = getattr(dask_scheduler, "_broker", None)
    if broker is not None:
        broker.truncate(topic)


def _raise_remote(exc: BaseException) -> None:
    """Raise a failed task's error here: our own one-line errors as they are, a task that kept
    killing its workers as one line, anything else (a bug) with its traceback."""
    from distributed.scheduler import KilledWorker

    if isinstance(exc, EvptError):
        raise exc.with_traceback(None) from None
    if isinstance(exc, KilledWorker):
        raise EvptError(
            f"a task of this job ended the worker it ran on too often ({exc}); the workers "
            "may be short of memory: give them more, or use smaller chunks"
        ) from None
    raise exc


@contextlib.contextmanager
def _scheduler_errors(where: Place) -> Iterator[None]:
    """A scheduler that cannot be reached or goes away as one line (`SchedulerGone`)."""
    from concurrent.futures import CancelledError

    from distributed.client import ClosedClientError
    from distributed.comm.core import CommClosedError

    try:
        yield
    except EvptError:
        raise
    except (CommClosedError, ClosedClientError, CancelledError, OSError, TimeoutError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise SchedulerGone(
            f"{where.label}: the Dask scheduler went away or cannot be reached ({reason}); "
            "the work finished so far is kept where the command keeps it (a sweep's finished "
            "chunks: run it again with --resume)"
        ) from None


def _run_task(task: Callable[..., Any], threads: int, *args: Any) -> Any:
    """On a worker: `task(*args)` with the engine on `threads` threads (numba's thread count
    is per calling thread, so it is set for each task)."""
    import numba

    env = os.environ.get(ENGINE_THREADS_ENV)
    if env:
        with contextlib.suppress(ValueError):
            threads = int(env)
    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    return task(*args)


class _EngineSetup:
    """A worker plugin: runs `setup()` once as each worker starts (e.g. compiles the kernels
    or loads them from numba's cache, which workers share when NUMBA_CACHE_DIR names one
    folder)."""

    name = "evpowertrain-engine"

    def __init__(self, setup: Callable[[], Any] | None):
        self.setup_call = setup

    def setup(self, worker) -> None:
        if self.setup_call is not None:
            self.setup_call()

    def teardown(self, worker) -> None:
        pass


@contextlib.contextmanager
def open_executor(
    where: Place,
    tasks: int | None = None,
    *,
    setup: Callable[[], Any] | None = None,
) -> Iterator[Executor]:
    """The `Executor` for a job of `tasks` tasks (None: many) at `where`: in this process when
    one worker is asked for or the job has a single task and no scheduler is named; else a
    local cluster started for the job (and stopped after it), or the cluster at the scheduler
    address. `setup` runs once on each worker before its first task."""
    if where.scheduler is None:
        workers = where.workers or cores()
        if tasks is not None:
            workers = min(workers, max(tasks, 1))
        if workers <= 1:
            yield Executor(where)
            return
    from distributed import Client

    cluster = client = executor = None
    # A scheduler gone is our one line; distributed's own log of it (reconnect attempts, the
    # tracebacks of the futures it cancels) would follow it on stderr.
    quiet = logging.getLogger("distributed.client")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)
    try:
        with _scheduler_errors(where):
            if where.scheduler is None:
                from distributed import LocalCluster

                cluster = LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",  # a free port: no clash with another cluster
                    worker_dashboard_address=None,
                    silence_logs=logging.ERROR,
                )
                client = Client(cluster, set_as_default=False)
                threads = max(1, cores() // workers)
            else:
                client = Client(where.scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
                threads = 1
            _wait_for_a_worker(client, where)
            executor = Executor(where, client, _slots(client, where), threads)
            client.register_plugin(_plugin(setup), name=_EngineSetup.name)
        yield executor
    finally:
        if executor is not None:
            executor.close()
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=5)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=10)
        quiet.setLevel(level)


def _wait_for_a_worker(client, where: Place) -> None:
    """Wait (at most `WORKER_WAIT_S`) for the cluster to have a worker: a cluster whose
    workers are still starting (a batch system's jobs) is not taken for a cluster of none."""
    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT_S)
    except TimeoutError:
        raise SchedulerGone(
            f"{where.label}: no worker joined within {WORKER_WAIT_S:.0f} s; start workers "
            "(dask worker ADDRESS) or check that they reach the scheduler"
        ) from None


def _plugin(setup: Callable[[], Any] | None):
    from distributed.diagnostics.plugin import WorkerPlugin

    class EngineSetup(_EngineSetup, WorkerPlugin):
        pass

    return EngineSetup(setup)


def _slots(client, where: Place) -> int:
    """The tasks a cluster runs at once: its workers' threads (at least 1)."""
    with _scheduler_errors(where):
        info = client.scheduler_info()
    threads = sum(int(w.get("nthreads", 1)) for w in info.get("workers", {}).values())
    return max(1, threads)


def _has_dashboard() -> bool:
    """Whether Dask's dashboard can be served (it needs bokeh, not a dependency)."""
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def estimated_seconds(designs: int, rate_per_s: float) -> float:
    """Seconds for `designs` at `rate_per_s` designs a second (inf for a rate of 0)."""
    return designs / rate_per_s if rate_per_s > 0 else math.inf
