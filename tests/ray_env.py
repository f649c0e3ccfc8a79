"""A fresh home folder and Ray temp folder for every test that starts Ray.

Ray keeps state between runs on a machine: ``~/.ray/auth_token`` (made by ``ray.init``, needed
by ``ray start --head`` with token authentication) and its sessions under the temp folder. A
test that found another's token would pass where a user's first command on a fresh machine
fails, so each Ray test runs with a new ``HOME``, a new ``RAY_TMPDIR`` and none of Ray's token
or address variables.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

# what a user's shell may set that would point Ray elsewhere than a fresh machine's defaults
RAY_VARIABLES = ("RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH", "RAY_AUTH_MODE", "RAY_ADDRESS")


@contextlib.contextmanager
def fresh_ray_env(monkeypatch: pytest.MonkeyPatch, home: Path) -> Iterator[Path]:
    """``home`` (made empty) as HOME and a new Ray temp folder, yielded and removed after.

    The temp folder is a short one under /tmp, not under pytest's tmp_path: Ray puts Unix
    sockets in it, and a socket's path must stay under about 107 characters.
    """
    home.mkdir(parents=True, exist_ok=True)
    assert not (home / ".ray").exists()
    temp = Path(tempfile.mkdtemp(prefix="ray"))
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("RAY_TMPDIR", str(temp))
    for name in RAY_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    try:
        yield temp
    finally:
        shutil.rmtree(temp, ignore_errors=True)


def token_auth_on() -> bool:
    """Whether the installed Ray runs with token authentication (Ray before it has none)."""
    try:
        from ray._raylet import AuthenticationMode, get_authentication_mode
    except ImportError:
        return False
    return get_authentication_mode() == AuthenticationMode.TOKEN
