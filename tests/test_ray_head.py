"""The Ray instance a command starts for itself: a head in its own process group, gone when the
command ends, and gone when the command is killed; it starts in a fresh home, where Ray has never
run (no ``~/.ray/auth_token``), and leaves no token there."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from tests.ray_env import fresh_ray_env

pytest.importorskip("ray")
pytestmark = pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads the processes from /proc")

DRIVER = textwrap.dedent("""
    import os, sys, time
    from deeptrack_cli import ray_head
    from deeptrack_cli.backends import open_backend
    from deeptrack_cli.workers import report

    def job(k):
        report(k)
        return k * k

    ray_head.start_early("ray", "", 1)
    with open_backend("ray", "", 1) as backend:
        print("group", os.getpgid(backend.head.process.pid), flush=True)
        print("answers", backend.run(job, [(1,), (2,), (3,)], 1, lambda message: None), flush=True)
        if sys.argv[1] == "hang":
            time.sleep(600)
""")


@pytest.fixture(autouse=True)
def fresh_home(tmp_path, monkeypatch):
    with fresh_ray_env(monkeypatch, tmp_path / "home"):
        yield
    assert not (tmp_path / "home" / ".ray" / "auth_token").exists()  # the head's token is written nowhere


def group_alive(group: int) -> bool:
    """Some process of the group runs (zombies aside: they wait for init to reap them)."""
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as stat:
                fields = stat.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == group and fields[0] != "Z":
            return True
    return False


def start_driver(how: str) -> tuple[subprocess.Popen, int]:
    driver = subprocess.Popen([sys.executable, "-c", DRIVER, how], stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": os.getcwd()})
    group = int(driver.stdout.readline().split()[1])
    return driver, group


def test_an_own_ray_instance_runs_the_jobs_and_is_gone_when_the_command_ends():
    driver, group = start_driver("end")
    assert driver.stdout.readline().strip() == "answers [1, 4, 9]"
    assert driver.wait(60) == 0
    assert not group_alive(group)  # every process of the head was stopped before the command returned


def test_an_own_ray_instance_does_not_outlive_a_killed_command():
    driver, group = start_driver("hang")
    assert driver.stdout.readline().strip() == "answers [1, 4, 9]"
    assert group_alive(group)
    driver.send_signal(signal.SIGKILL)
    driver.wait(10)
    deadline = time.monotonic() + 10
    while group_alive(group) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not group_alive(group)  # its watcher saw the command gone and stopped the head


def test_a_head_started_early_for_other_cpus_is_replaced(monkeypatch):
    from deeptrack_cli import ray_head

    started = []
    monkeypatch.setattr(ray_head, "LocalHead", lambda cpus: started.append(cpus) or _FakeHead(cpus))
    monkeypatch.setattr(ray_head, "can_start_head", lambda: True)
    monkeypatch.setattr(ray_head, "_early", None)
    ray_head.start_early("local", "", 2)
    ray_head.start_early("ray", "auto", 2)
    assert started == []  # only a command that starts its own instance starts one early
    ray_head.start_early("ray", "", 2)
    early = ray_head._early
    assert ray_head.take_head(2) is early and ray_head._early is None
    ray_head.start_early("ray", "", 2)
    replaced = ray_head._early
    assert ray_head.take_head(1).cpus == 1 and replaced.stopped
    assert started == [2, 2, 1]


class _FakeHead:
    def __init__(self, cpus: int):
        self.cpus, self.stopped = cpus, False

    def failure(self):
        return None

    def stop(self):
        self.stopped = True
