"""Workers of a parallel stage stop when the process that started them is killed (SIGKILL or
SIGTERM from a scheduler), instead of training on into the run folder."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def write_pid_and_sleep(folder: str) -> None:
    """A job: say which process runs it, then work far longer than the test waits."""
    (Path(folder) / f"pid-{os.getpid()}").write_text("")
    time.sleep(120)


def running(pid: int) -> bool:
    """Whether ``pid`` still runs (a zombie, finished but not yet reaped, does not)."""
    if Path("/proc/self/stat").exists():  # Linux: the process state follows the name in brackets
        stat = Path(f"/proc/{pid}/stat")
        return stat.exists() and stat.read_text().rsplit(")", 1)[-1].split()[0] != "Z"
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def wait_for(condition, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.2)
    return condition()


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_workers_stop_when_their_parent_is_killed(tmp_path, how):
    code = ("import sys; from deeptrack_cli.workers import run_in_workers; "
            "from tests.test_worker_exit import write_pid_and_sleep; "
            "run_in_workers(write_pid_and_sleep, [(sys.argv[1],)] * 2, 2, lambda message: None)")
    parent = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], cwd=ROOT)
    try:
        assert wait_for(lambda: len(list(tmp_path.glob("pid-*"))) == 2, 90), "the workers never started"
        workers = [int(path.name.split("-")[1]) for path in tmp_path.glob("pid-*")]
        assert all(running(pid) for pid in workers)
        parent.send_signal(how)
        parent.wait(30)
        assert wait_for(lambda: not any(running(pid) for pid in workers), 15), "a worker outlived its parent"
    finally:
        parent.kill()
        for path in tmp_path.glob("pid-*"):
            with contextlib.suppress(ProcessLookupError):
                os.kill(int(path.name.split("-")[1]), signal.SIGKILL)
