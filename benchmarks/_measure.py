"""Helpers for the benchmarks: run a command and sample the peak memory of its process tree."""

from __future__ import annotations

import os
import subprocess
import time

from deeptrack_cli.monitor import tree_rss_mb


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
