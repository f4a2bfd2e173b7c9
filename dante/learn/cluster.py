"""Folds as tasks on a Dask distributed cluster (`dante train --workers N` or `--scheduler ADDRESS`).

Each fold of a run is one task, and the model on all labelled frames one more once the folds are in; a
task trains exactly what the serial run trains (the same seeds, the same pretraining computed again
where it is needed, the same torch threads), so its weights are the serial run's bit for bit. The
client writes each fold's checkpoint as its task ends (so `--resume` picks up after a crash or a
cancelled job) and shows the workers' epochs through a Dask queue. Nothing here is imported by a
serial run: the cluster packages are the optional `cluster` extra.
"""

from __future__ import annotations

import sys
import uuid
from collections.abc import Callable, Sequence
from typing import Any

from dante.errors import InputError

POLL_SECONDS = 0.5  # how often the client looks for finished tasks and epoch records


class QueueProgress:
    """A progress callback that works on a worker: each epoch record goes to the client through a named
    Dask queue (picklable: the queue is found by its name where the task runs)."""

    def __init__(self, name: str, prefix: str):
        self.name, self.prefix = name, prefix
        self._queue: Any = None

    def __getstate__(self):
        return {"name": self.name, "prefix": self.prefix}

    def __setstate__(self, state):
        self.name, self.prefix, self._queue = state["name"], state["prefix"], None

    def __call__(self, label: str, record: dict) -> None:
        from distributed import Queue

        if self._queue is None:
            self._queue = Queue(self.name)
        self._queue.put((f"{self.prefix}{label}", record))


def run_task(threads: int, function: Callable, *args: Any) -> Any:
    """What a worker runs: `function(*args)` with the run's torch threads."""
    import torch

    torch.set_num_threads(threads)
    return function(*args)


class Cluster:
    """A Dask client on a local cluster of `workers` processes (one thread each), or on the scheduler at
    `scheduler`; a context manager."""

    def __init__(self, workers: int | None = None, scheduler: str | None = None, threads: int = 1):
        if (workers is None) == (scheduler is None):
            raise InputError("expected --workers N or --scheduler ADDRESS")
        if workers is not None and workers < 1:
            raise InputError(f"--workers: expected at least 1 worker, found {workers}")
        self.workers, self.scheduler, self.threads = workers, scheduler, threads or 1  # 0: one per worker
        self.client: Any = None
        self._local: Any = None
        self.queue_name = f"dante-progress-{uuid.uuid4().hex}"

    def __enter__(self) -> "Cluster":
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise InputError("--workers and --scheduler need Dask distributed: pip install 'dask[distributed]' "
                             "(or this project's `cluster` extra)") from None
        if self.scheduler is not None:
            try:
                self.client = Client(self.scheduler, timeout=10)
            except OSError as e:
                raise InputError(f"--scheduler {self.scheduler}: no Dask scheduler answered ({e})") from None
        else:
            self._local = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None, host="127.0.0.1")
            self.client = Client(self._local)
        return self

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
        if self._local is not None:
            self._local.close()

    def progress(self, prefix: str) -> QueueProgress:
        return QueueProgress(self.queue_name, prefix)

    def run(self, tasks: Sequence[tuple[Any, Callable, tuple]], on_done: Callable[[Any, Any], None],
            progress: Callable[[str, dict], None] | None = None) -> dict:
        """Run each (key, function, args) as one task; `on_done(key, result)` on the client as each ends
        (in the order they end); the epoch records the tasks send go to `progress`. Returns key -> result."""
        from distributed import Queue, wait

        queue = Queue(self.queue_name, client=self.client)
        futures = {self.client.submit(run_task, self.threads, function, *args, key=f"dante-{key}-{uuid.uuid4().hex}",
                                      pure=False): key for key, function, args in tasks}
        results: dict = {}
        pending = set(futures)
        while pending:
            try:
                done, pending = wait(list(pending), timeout=POLL_SECONDS, return_when="FIRST_COMPLETED")
            except TimeoutError:
                done = set()
            self._drain(queue, progress)
            for future in done:
                key = futures[future]
                results[key] = future.result()  # a task's error is raised here, naming its traceback
                on_done(key, results[key])
        self._drain(queue, progress)
        return results

    @staticmethod
    def _drain(queue, progress) -> None:
        try:
            records = queue.get(batch=True)
        except Exception as e:  # the cluster going away as the run ends: the bars miss its last epochs
            print(f"dante: warning: training progress from the cluster was lost ({type(e).__name__}: {e})",
                  file=sys.stderr)
            return
        for label, record in records:
            if progress is not None:
                progress(label, record)
