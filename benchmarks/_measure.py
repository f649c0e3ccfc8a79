"""Helpers for the benchmarks: run a command and sample the peak memory of its process tree."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path


def _children(pid: int) -> list[int]:
    try:
        tasks = Path(f"/proc/{pid}/task")
        kids = []
        for task in tasks.iterdir():
            text = (task / "children").read_text().split()
            kids += [int(k) for k in text]
        return kids
    except OSError:
        return []


def _rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def tree_rss_mb(pid: int) -> tuple[float, float]:
    """(sum over the process tree, largest single process) resident memory in MB."""
    todo, seen, rss = [pid], set(), []
    while todo:
        current = todo.pop()
        if current in seen:
            continue
        seen.add(current)
        rss.append(_rss_mb(current))
        todo += _children(current)
    return sum(rss), max(rss, default=0.0)


def run_measured(command: list[str], env: dict | None = None, interval: float = 0.2) -> dict:
    """Run ``command``; wall seconds, exit code, peak tree and peak single-process RSS (MB)."""
    start = time.monotonic()
    process = subprocess.Popen(command, env={**os.environ, **(env or {})}, stdout=subprocess.PIPE,
                               stderr=subprocess.DEVNULL, text=True)
    peak_tree = peak_single = 0.0
    while process.poll() is None:
        total, single = tree_rss_mb(process.pid)
        peak_tree, peak_single = max(peak_tree, total), max(peak_single, single)
        time.sleep(interval)
    stdout = process.stdout.read() if process.stdout else ""
    return {
        "command": " ".join(command), "returncode": process.returncode, "seconds": time.monotonic() - start,
        "peak_tree_mb": peak_tree, "peak_process_mb": peak_single, "stdout": stdout,
    }
