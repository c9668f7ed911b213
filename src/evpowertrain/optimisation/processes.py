"""A study's payload cases in parallel processes, one case's runs (in lockstep) in each.

With a fast engine, pymoo's per-generation work (mating, survival, about 15 ms a run and
generation) is most of an optimisation, and it runs in one Python thread; the cases' runs share
nothing (each case's designs go to the engine in their own calls), so two cases in two
processes take both cores for it. Each run keeps its own random stream and the engine computes
each design alone, so the fronts are those of one process, bit for bit.

Workers are spawned (not forked: numba's worker threads do not survive a fork), each with an
equal share of the engine's threads; their progress comes back through a queue to the
caller's `on_generation`, in this process. A worker whose parent has gone (killed) stops at its
next generation, so that it does not write checkpoints beside a resumed run.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

_worker: dict[str, Any] = {}  # this worker process's queue and parent (set by `_start_worker`)


def in_processes(
    task: Callable[..., Any],
    jobs: Sequence[tuple],
    processes: int,
    on_progress: Callable[..., None] | None,
) -> list[Any]:
    """`task(*job)` for each job in `processes` spawned processes, results in the jobs'
    order; `report(*item)` in a worker calls `on_progress(*item)` here (a raise there is
    raised here once the jobs end, as is a job's own). `task` must be a module-level
    function, and the caller's main module guarded by `if __name__ == "__main__":`."""
    import numba

    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    threads = max(1, numba.get_num_threads() // processes)
    failed: list[BaseException] = []

    def drain() -> None:
        while (item := queue.get()) is not None:
            if on_progress is not None and not failed:
                try:
                    on_progress(*item)
                except BaseException as exc:  # raised again in the caller's thread
                    failed.append(exc)

    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    try:
        with ProcessPoolExecutor(
            max_workers=processes,
            mp_context=context,
            initializer=_start_worker,
            initargs=(queue, threads, os.getpid()),
        ) as pool:
            futures = [pool.submit(task, *job) for job in jobs]
            results = [f.result() for f in futures]
    finally:
        queue.put(None)
        reader.join()
    if failed:
        raise failed[0]
    return results


def _start_worker(queue, threads: int, parent: int) -> None:
    import numba

    numba.set_num_threads(threads)
    _worker.update(queue=queue, parent=parent)


def report(*item: Any) -> None:
    """In a worker: send `item` to the caller's `on_progress`; stop if the caller is gone."""
    check_parent()
    _worker["queue"].put(item)


def check_parent(*_: Any) -> None:
    """In a worker: stop (at once, writing nothing more) if the caller's process is gone."""
    if os.getppid() != _worker["parent"]:
        os._exit(1)
