"""Wall time and peak memory of a piece of work, this process and its children together."""

from __future__ import annotations

import contextlib
import os
import threading
import time

import psutil


def tree_rss_mb(pid: int) -> tuple[float, float]:
    """(sum over the process tree, largest single process) resident memory in MB."""
    try:
        root = psutil.Process(pid)
        processes = [root, *root.children(recursive=True)]
    except psutil.Error:
        return 0.0, 0.0
    rss = []
    for process in processes:
        with contextlib.suppress(psutil.Error):  # it ended while we looked
            rss.append(process.memory_info().rss / 2**20)
    return sum(rss), max(rss, default=0.0)


class StageMonitor:
    """``with StageMonitor() as m: ...`` then ``m.seconds``, ``m.peak_mb`` (sampled every 0.5 s)."""

    def __init__(self, interval: float = 0.5):
        self.interval = interval
        self.seconds = 0.0
        self.peak_mb = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self) -> None:
        while not self._stop.is_set():
            self.peak_mb = max(self.peak_mb, tree_rss_mb(os.getpid())[0])
            self._stop.wait(self.interval)

    def __enter__(self) -> StageMonitor:
        self._start = time.monotonic()
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self.peak_mb = max(self.peak_mb, tree_rss_mb(os.getpid())[0])
        self.seconds = time.monotonic() - self._start
