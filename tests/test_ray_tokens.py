"""`--backend ray` on a machine where Ray never ran: the real command, from a fresh home.

Recent Ray's ``ray start --head`` refuses to start without a token, and only ``ray.init`` makes
one (in ``~/.ray/auth_token``); a command that starts its own head gives it a token of its own.
A cluster named by ``--ray-address`` is joined with the cluster's token, and without it the
command stops with one line saying where to put it.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

import h5py
import pytest

from tests.conftest import TINY_H, TINY_W
from tests.ray_env import fresh_ray_env, token_auth_on

pytest.importorskip("ray")

COLLECT = [sys.executable, "-m", "deeptrack_cli", "collect", "--positions", "2", "--pairs", "2",
           "--image-size", f"{TINY_W}x{TINY_H}", "--backend", "ray"]


@pytest.fixture
def home(tmp_path, monkeypatch):
    """A home folder where Ray never ran, HOME for the test and the commands it starts."""
    with fresh_ray_env(monkeypatch, tmp_path / "home"):
        yield tmp_path / "home"


def command(*args, **environment) -> subprocess.CompletedProcess:
    return subprocess.run([*COLLECT, *map(str, args)], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": os.getcwd(), **environment})


def test_collect_on_ray_works_first_time_from_a_fresh_home(home, tmp_path):
    out = tmp_path / "ray.h5"
    result = command("--workers", "2", "--out", out)
    assert result.returncode == 0, result.stderr
    with h5py.File(out, "r") as handle:
        assert handle.attrs["config"]
    assert not (home / ".ray" / "auth_token").exists()  # the head's own token is written nowhere


def test_a_cluster_is_joined_with_its_own_token_and_without_it_is_one_line(home, tmp_path):
    from deeptrack_cli.ray_head import LocalHead

    head = LocalHead(1)  # a one-node "cluster" with a token of its own
    try:
        deadline = time.monotonic() + 60
        while True:
            assert head.failure() is None, head.failure()
            try:
                socket.create_connection(("127.0.0.1", head.port), timeout=1).close()
                break
            except OSError:
                assert time.monotonic() < deadline, "the head did not come up"
                time.sleep(0.2)
        if token_auth_on():
            refused = command("--ray-address", head.address, "--out", tmp_path / "refused" / "x.h5")
            assert refused.returncode == 2, refused.stderr
            lines = refused.stderr.strip().splitlines()
            assert len(lines) == 1, refused.stderr
            assert "needs its auth token and this machine has none" in lines[0] and "ray get-auth-token" in lines[0]
            assert not (tmp_path / "refused" / "x.h5").exists()
        joined = command("--ray-address", head.address, "--out", tmp_path / "joined.h5", RAY_AUTH_TOKEN=head.token)
        assert joined.returncode == 0, joined.stderr
        assert (tmp_path / "joined.h5").exists()
    finally:
        head.stop()
