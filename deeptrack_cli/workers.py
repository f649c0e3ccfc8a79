"""Jobs in worker processes that report progress to the parent: the one seam every parallel stage uses.

Collection (a position or an episode a job), cross-validation (a fold a job) and closed-loop
tracking (a few episodes a job) all run this way: the parent waits on the jobs, hands every
message a worker ``report``s to ``on_message`` and gets every job's return value back, in job
order. Where the jobs run is the backend's choice (deeptrack_cli.backends): ``local`` spawns
processes on this machine (with one worker the jobs run in this process), ``ray`` runs them as
Ray tasks (deeptrack_cli.ray_jobs). A job draws from its own seed streams and writes its own
shard, so what the stage makes does not depend on the backend or the worker count.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any, Protocol

from deeptrack_cli.configs.backend import LOCAL

PARENT_POLL_SECONDS = 1.0  # how often a worker checks that the process that started it is still there
EXIT_ORPHANED = 3  # a worker's exit status when it stopped because its parent was gone

_sink: Callable[[Any], None] | None = None  # where ``report`` sends messages in this process
_worker = False  # True in a process (or Ray task) that has a share of the cores, not all of them


def set_sink(sink: Callable[[Any], None] | None, worker: bool) -> tuple[Callable[[Any], None] | None, bool]:
    """Route ``report`` to ``sink``; returns what was set before (a backend's hook, not for stages)."""
    global _sink, _worker
    previous = _sink, _worker
    _sink, _worker = sink, worker
    return previous


def _init(progress_queue, parent: int) -> None:
    set_sink(progress_queue.put, worker=True)
    threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True, name="exit-with-parent").start()


def _exit_with_parent(parent: int) -> None:
    """Stop this worker once the process that started it is gone.

    A parent stopped by SIGTERM or SIGKILL (a scheduler, `kill`) cannot shut its pool down, and
    its workers would train on into the run folder unseen, racing the resumed run. The last
    finished epoch or shard stays on disk, so the resumed run starts from there.
    """
    while True:
        time.sleep(PARENT_POLL_SECONDS)
        if os.getppid() != parent:
            os._exit(EXIT_ORPHANED)


def report(message: Any) -> None:
    """Send ``message`` to the parent (call it inside a job)."""
    if _sink is not None:
        _sink(message)


def in_worker() -> bool:
    """True inside a worker (which then has a share of the cores, not all of them)."""
    return _worker


class Backend(Protocol):
    """Runs jobs: ``function(*args)`` for every ``args``; the results in job order."""

    name: str

    def run(self, function: Callable, jobs: list[tuple], workers: int, on_message: Callable[[Any], None],
            shared: Path | None, cpus_per_job: int = 1) -> list[Any]:
        """``workers``: processes on this machine (a local backend); ``shared``: the folder the
        jobs write to, which every machine running them must see; ``cpus_per_job``: what a
        scheduler (Ray) reserves for each job (a cv fold trains on several threads)."""
        ...


class LocalBackend:
    """Spawned processes on this machine; one worker runs the jobs in this process."""

    name = LOCAL

    def run(self, function: Callable, jobs: list[tuple], workers: int, on_message: Callable[[Any], None],
            shared: Path | None = None, cpus_per_job: int = 1) -> list[Any]:
        if workers <= 1:
            return _run_here(function, jobs, on_message)
        ctx = mp.get_context("spawn")
        progress_queue = ctx.Queue()
        with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init,
                                 initargs=(progress_queue, os.getpid())) as pool:
            futures = [pool.submit(function, *args) for args in jobs]
            pending = set(futures)
            while pending:
                finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
                _drain(progress_queue, on_message)
                for future in finished:
                    future.result()
            _drain(progress_queue, on_message)
            return [future.result() for future in futures]


def run_in_workers(function: Callable, jobs: Iterable[tuple], workers: int, on_message: Callable[[Any], None],
                   backend: Backend | None = None, shared: Path | None = None, cpus_per_job: int = 1) -> list[Any]:
    """``function(*args)`` for every ``args`` of ``jobs`` on ``backend`` (local processes without one).

    Returns every job's result, in job order, when all have finished; a job's exception is
    raised here. On the local backend ``workers`` <= 1 runs the jobs one after the other in
    this process.
    """
    return (backend or LocalBackend()).run(function, list(jobs), workers, on_message, shared, cpus_per_job)


def _run_here(function: Callable, jobs: list[tuple], on_message: Callable[[Any], None]) -> list[Any]:
    previous = set_sink(on_message, worker=_worker)
    try:
        return [function(*args) for args in jobs]
    finally:
        set_sink(*previous)


def _drain(progress_queue, on_message: Callable[[Any], None]) -> None:
    while True:
        try:
            message = progress_queue.get_nowait()
        except queue.Empty:
            return
        on_message(message)
