"""What the episode benchmarks share: where the episodes run, which ones, and the machine line of their figures."""

from __future__ import annotations

import argparse
import os
import platform


def add_backend_options(parser: argparse.ArgumentParser) -> None:
    """--workers, --backend and --ray-address, as `deeptrack track` and `collect` take them."""
    parser.add_argument("--workers", type=int, default=0, help="processes (or a local Ray instance's CPUs); 0: all")
    parser.add_argument("--backend", default="local", help="'local' processes or 'ray' tasks (see docs/cluster.md)")
    parser.add_argument("--ray-address", default="", help="--backend ray: '' a local instance, 'auto', ray://HOST:PORT")


def add_frame_timing_options(parser: argparse.ArgumentParser, model: str, world: str) -> None:
    """--model, --world, --scenario, --episodes, --seconds, --seed and --threads of a benchmark that times a
    follower's frames in a few tuning-seed episodes on one core."""
    parser.add_argument("--model", default=model)
    parser.add_argument("--world", default=world)
    parser.add_argument("--scenario", default="uniform", help="what the target does (the environment's scenarios)")
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--threads", type=int, default=1)


def machine() -> str:
    """The processor and the cores this process may use, as the figures files record them."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return f"{platform.processor() or platform.machine()}, {cores} cores"
