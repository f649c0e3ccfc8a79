"""Helpers for the benchmarks: run a command and sample the peak memory of its process tree; a per-frame time's
figures."""

from __future__ import annotations

import os
import subprocess
import time

import numpy as np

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


def frame_figures(series: dict[str, list[float]]) -> dict[str, dict[str, float]]:
    """Each named series of seconds a frame as its median, 95th percentile and mean in ms; each printed too."""
    figures = {name: {"median_ms": 1000 * float(np.median(values)), "p95_ms": 1000 * float(np.percentile(values, 95)),
                      "mean_ms": 1000 * float(np.mean(values))} for name, values in series.items()}
    for name, row in figures.items():
        print(f"{name:<15} median {row['median_ms']:.2f} ms, p95 {row['p95_ms']:.2f} ms, mean {row['mean_ms']:.2f} ms")
    return figures
