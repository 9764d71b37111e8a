"""The resumable job loop that sweeps (studies.sweep) and collection (studies.collect, and studies.dagger
through it) share.

    with executor(backend, workers, address) as pool, open_log(log_path) as log:   # dataio.jsonl
        run_jobs(pool, next_job, lambda tag, rec: append_record(log, rec), in_flight=2 * workers)

A job is a picklable call (function, args) run in a worker process (or a Ray task); `next_job(n)` is
asked for the next one whenever fewer than `in_flight` run (n of them now) and returns
(function, args, tag) or None for "nothing to start now"; every result comes back on this process
through `on_done(tag, result)`, in completion order, which records it at once (`append_record`:
one JSON line, flushed and fsynced, into a log opened by `dataio.jsonl.open_log`, which first
repairs a line cut by an earlier kill), so a killed run loses at most the jobs in flight and a resume
skips every recorded one. The loop ends when nothing runs and `next_job` has nothing to start.
"""
from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from typing import Any, Callable

from dataio.jsonl import append_record, open_log  # noqa: F401  (re-exported: the loop's callers append with it)

BACKENDS = ("pool", "ray")

NextJob = Callable[[int], "tuple[Callable, tuple, Any] | None"]


def executor(backend: str = "pool", workers: int | None = None, address: str | None = None) -> tuple[Executor, int]:
    """(executor, workers): a spawn-context process pool on this machine, or Ray tasks
    (studies.ray_backend: a local instance, or the cluster at `address`); `workers` defaults to the
    CPU count (the CPUs Ray reports)."""
    if backend not in BACKENDS:
        raise ValueError(f"--backend {backend!r}: allowed {list(BACKENDS)}")
    if address is not None and backend != "ray":
        raise ValueError(f"--address {address!r} is for --backend ray only")
    if backend == "ray":
        from studies.ray_backend import RayExecutor

        ray_pool = RayExecutor(address=address, num_cpus=workers)
        return ray_pool, workers or ray_pool.workers
    workers = workers or os.cpu_count() or 1
    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                               initializer=exit_with_parent, initargs=(os.getpid(),)), workers


def exit_with_parent(parent_pid: int, period_s: float = 1.0) -> None:
    """A pool worker's initializer: a daemon thread ends this process within `period_s` of its parent's
    death. Without it a `kill` (or kill -9) of `msarnn collect` / `sweep` left its workers running on,
    using the cores and writing episodes into the output folder after the run was stopped."""
    import threading
    import time

    def watch() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(1)
            time.sleep(period_s)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def run_jobs(pool: Executor, next_job: NextJob, on_done: Callable[[Any, Any], None], in_flight: int) -> None:
    """Keep up to `in_flight` jobs of `next_job` running on `pool`; hand each result to `on_done` (module docstring)."""
    pending: dict = {}

    def fill() -> None:
        while len(pending) < max(1, in_flight):
            job = next_job(len(pending))
            if job is None:
                return
            fn, args, tag = job
            pending[pool.submit(fn, *args)] = tag

    fill()
    while pending:
        finished, _ = wait(pending, return_when=FIRST_COMPLETED)
        for fut in finished:
            on_done(pending.pop(fut), fut.result())
        fill()


