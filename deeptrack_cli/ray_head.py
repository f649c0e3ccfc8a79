"""A Ray instance of this machine alone, for a command run with ``--backend ray`` and no address.

The instance is a Ray head in its own process group (``ray start --head --block``), not one
``ray.init`` starts inside the driver, for two reasons measured on a 2-core machine: it can be
started before the command imports its stage (torch, pybullet: some 2 s) so that both happen
at once, and it stops at once by killing its process group, where ``ray.shutdown`` of an
instance started in the driver waits about 1.4 s for Ray's processes to exit. Together they
take about 4 s off every command (docs/benchmarks.md).

A small shell loop in the same group watches the driver and kills the group when the driver
is gone, so a driver killed at any moment leaves no Ray processes behind; it does the same when
the head itself exits, so a head that fails to start is reported at once. This module does not
import Ray: the CLI calls ``start_early`` before it imports anything heavy.

Recent Ray runs with token authentication by default, and ``ray start --head`` refuses to start
without a token (``RAY_AUTH_TOKEN``, ``RAY_AUTH_TOKEN_PATH`` or ``~/.ray/auth_token``); only
``ray.init`` makes one, so on a machine that never ran Ray the head would not start. The head
therefore gets a token of its own in ``RAY_AUTH_TOKEN``, made for it and written nowhere, and the
driver joins with the same one (deeptrack_cli.ray_jobs). Nothing else joins a one-node instance,
so it need not be the user's token; a Ray without token authentication ignores it.
"""

from __future__ import annotations

import atexit
import contextlib
import importlib.util
import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

from deeptrack_cli.configs.backend import RAY

WATCH_SECONDS = 0.5  # how often the watcher looks for the driver
TOKEN_VARIABLE = "RAY_AUTH_TOKEN"  # Ray reads a token here before RAY_AUTH_TOKEN_PATH and ~/.ray/auth_token
TOKEN_PATH_VARIABLE = "RAY_AUTH_TOKEN_PATH"
_early: LocalHead | None = None


class LocalHead:
    """A one-node Ray cluster of ``cpus`` CPUs (0: one per core) on a free local port."""

    def __init__(self, cpus: int) -> None:
        self.cpus = cpus
        self.port = _free_port()
        handle, log = tempfile.mkstemp(prefix="deeptrack-ray-head-", suffix=".log")
        os.close(handle)
        self.log = Path(log)
        start = [sys.executable, "-m", "ray.scripts.scripts", "start", "--head", "--block", f"--port={self.port}",
                 "--include-dashboard=false", "--disable-usage-stats", "--no-monitor",
                 "--include-log-monitor=false"] + ([f"--num-cpus={cpus}"] if cpus else [])
        # the group ends when the driver is gone, or when the head is (``failure`` then reads its log)
        watcher = (f"{subprocess.list2cmdline(start)} >{self.log} 2>&1 &\n"
                   "head=$!\n"
                   f"while kill -0 {os.getpid()} 2>/dev/null && kill -0 $head 2>/dev/null; do sleep {WATCH_SECONDS};"
                   " done\n"
                   "kill -9 0\n")
        self.token = secrets.token_hex(32)  # this head's own (the module's docstring), as long as Ray's own
        environment = {**token_environment(self.token), "RAY_USAGE_STATS_ENABLED": "0"}
        self.process = subprocess.Popen(["/bin/sh", "-c", watcher], start_new_session=True, env=environment,
                                        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    @property
    def address(self) -> str:
        return f"127.0.0.1:{self.port}"

    def failure(self) -> str | None:
        """Why the head is gone (the last line of its log), or None while it runs."""
        if self.process.poll() is None:
            return None
        lines = self.log.read_text(errors="replace").strip().splitlines() if self.log.exists() else []
        return lines[-1] if lines else f"it exited with status {self.process.returncode}"

    def stop(self) -> None:
        """Kill every process of the instance at once; nothing of it holds the command's data."""
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait()
        self.log.unlink(missing_ok=True)


def token_environment(token: str) -> dict[str, str]:
    """This process's environment with ``token`` as Ray's only token source (a file RAY_AUTH_TOKEN_PATH
    names would be a second one, and an unreadable one an error)."""
    environment = {**os.environ, TOKEN_VARIABLE: token}
    environment.pop(TOKEN_PATH_VARIABLE, None)
    return environment


def can_start_head() -> bool:
    return os.name == "posix" and Path("/bin/sh").exists() and importlib.util.find_spec("ray") is not None


def start_early(backend: str, address: str, cpus: int) -> None:
    """Start the instance a stage will ask for, before the stage's imports (see the module's
    docstring). Nothing happens unless the stage will start its own instance here."""
    global _early
    if backend == RAY and not address and _early is None and can_start_head():
        _early = LocalHead(cpus)
        atexit.register(_stop_unused)


def take_head(cpus: int) -> LocalHead:
    """The instance ``start_early`` started for ``cpus`` CPUs, or a new one; the caller stops it."""
    global _early
    head, _early = _early, None
    if head is not None and head.cpus == cpus and head.failure() is None:
        return head
    if head is not None:
        head.stop()
    return LocalHead(cpus)


def _stop_unused() -> None:
    global _early
    if _early is not None:
        _early.stop()
        _early = None


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]
