"""Wall time and peak memory of a piece of work, this process and its children together."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path


def _rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def _children(pid: int) -> list[int]:
    kids = []
    try:
        for task in Path(f"/proc/{pid}/task").iterdir():
            kids += [int(k) for k in (task / "children").read_text().split()]
    except OSError:
        pass
    return kids


def tree_rss_mb(pid: int) -> tuple[float, float]:
    """(sum over the process tree, largest single process) resident memory in MB (Linux)."""
    todo, seen, rss = [pid], set(), []
    while todo:
        current = todo.pop()
        if current not in seen:
            seen.add(current)
            rss.append(_rss_mb(current))
            todo += _children(current)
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
