"""Sweeps on Ray: the sweep's episode jobs as Ray tasks, for studies larger than one machine.

    msarnn sweep scenarios/sweeps/table3.toml --out runs/table3 --backend ray                 # local Ray
    msarnn sweep scenarios/sweeps/table3.toml --out runs/table3 --backend ray --address auto  # the cluster
                                                                     # this node belongs to (docs/scenarios.md)

`RayExecutor` is the part of `concurrent.futures.Executor` that the job loop (`studies.jobs.run_jobs`) uses —
`submit(fn, *args)` returning a `concurrent.futures.Future`, and use as a context manager — so the
sweep loop, its records, its episodes.jsonl (written only by the driver, as each result arrives)
and its `--resume` are the process pool's, unchanged. Each job is one Ray task of one CPU (the
episode runs single-threaded, as in the pool); `workers` = the CPUs Ray reports.

Workers import this project by module name (`studies.sweep._run_job`), so every node must have it
installed (`pip install -e '.[ray]'`) at a path where the sweep's checkpoints resolve; videos and
traces are written by the worker that ran the episode, so OUT should be on a shared filesystem when
they are asked for. A Ray instance this executor started is shut down on exit; one that was already
running (ray.init in the caller, or a cluster) is left alone. Each task reports the node it ran on;
at the end one line on stderr says how many tasks ran on how many nodes (`tasks_per_node`).
"""
from __future__ import annotations

import logging
import sys
import threading
from collections import Counter
from concurrent.futures import Future
from typing import Any, Callable

INSTALL_HINT = "--backend ray needs Ray: pip install -e '.[ray]' (the version is pinned in constraints.txt)"


class RayUnavailable(ModuleNotFoundError):
    """Ray is not installed (a user error: the message says how to install it)."""


class RayExecutor:
    def __init__(self, address: str | None = None, num_cpus: int | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise RayUnavailable(INSTALL_HINT) from None
        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            kwargs: dict[str, Any] = {"address": address, "include_dashboard": False, "logging_level": logging.WARNING}
            if address is None and num_cpus is not None:
                kwargs["num_cpus"] = int(num_cpus)  # a local instance of that size; a cluster has its own
            ray.init(**kwargs)
        self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._remote = ray.remote(num_cpus=1)(_on_node)
        self.tasks_per_node: Counter[str] = Counter()  # Ray node id -> tasks that finished there
        self._lock = threading.Lock()

    def submit(self, fn: Callable, *args) -> Future:
        """`fn(*args)` as one Ray task of one CPU; the Future holds its result (the node it ran on is counted)."""
        inner, outer = self._remote.remote(fn, *args).future(), Future()

        def unwrap(f: Future) -> None:
            if f.exception() is not None:
                outer.set_exception(f.exception())
                return
            node, result = f.result()
            with self._lock:
                self.tasks_per_node[node] += 1
            outer.set_result(result)

        inner.add_done_callback(unwrap)
        return outer

    def shutdown(self) -> None:
        if self.tasks_per_node:
            counts = ", ".join(f"{node[:8]}…: {n}" for node, n in self.tasks_per_node.most_common())
            print(f"ray: {sum(self.tasks_per_node.values())} tasks ran on {len(self.tasks_per_node)} node(s) "
                  f"({counts})", file=sys.stderr, flush=True)
            self.tasks_per_node.clear()
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()
        self._started = False

    def __enter__(self) -> "RayExecutor":
        return self

    def __exit__(self, *exc) -> None:
        self.shutdown()


def _on_node(fn: Callable, *args) -> tuple[str, Any]:
    """The Ray task: (the id of the node it ran on, fn(*args))."""
    import ray

    return ray.get_runtime_context().get_node_id(), fn(*args)
