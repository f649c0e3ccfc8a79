"""Jobs in spawned worker processes that report progress to the parent through one queue.

Collection (a position or an episode a job), cross-validation (a fold a job) and the
continuous loop (a few episodes a job) all run this way: the parent waits on the jobs and
hands every message a worker ``report``s to ``on_message``. With one worker the jobs run in
this process, and ``report`` hands its messages on directly.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

_queue = None  # set in each worker by ``_init``
_inline: Callable[[Any], None] | None = None  # set while jobs run in this process


def _init(progress_queue) -> None:
    global _queue
    _queue = progress_queue


def report(message: Any) -> None:
    """Send ``message`` to the parent (call it inside a job)."""
    if _queue is None:
        _inline(message)
    else:
        _queue.put(message)


def in_worker() -> bool:
    """True inside a spawned worker (which then has a share of the cores, not all of them)."""
    return _queue is not None


def run_in_workers(function: Callable, jobs: Iterable[tuple], workers: int,
                   on_message: Callable[[Any], None]) -> None:
    """``function(*args)`` for every ``args`` of ``jobs`` in ``workers`` spawned processes.

    Returns when every job has finished; a job's exception is raised here. ``workers`` <= 1
    runs the jobs one after the other in this process.
    """
    if workers <= 1:
        _run_here(function, jobs, on_message)
        return
    ctx = mp.get_context("spawn")
    progress_queue = ctx.Queue()
    with ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init, initargs=(progress_queue,)) as pool:
        pending = {pool.submit(function, *args) for args in jobs}
        while pending:
            finished, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            _drain(progress_queue, on_message)
            for future in finished:
                future.result()
        _drain(progress_queue, on_message)


def _run_here(function: Callable, jobs: Iterable[tuple], on_message: Callable[[Any], None]) -> None:
    global _inline
    previous, _inline = _inline, on_message
    try:
        for args in jobs:
            function(*args)
    finally:
        _inline = previous


def _drain(progress_queue, on_message: Callable[[Any], None]) -> None:
    while True:
        try:
            message = progress_queue.get_nowait()
        except queue.Empty:
            return
        on_message(message)
