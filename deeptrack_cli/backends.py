"""The backend a stage's config names: ``local`` processes or ``ray`` tasks, opened before any write."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from deeptrack_cli.configs.backend import LOCAL, RAY, check_backend
from deeptrack_cli.ray_jobs import RayBackend
from deeptrack_cli.workers import Backend, LocalBackend


@contextlib.contextmanager
def open_backend(backend: str = LOCAL, ray_address: str = "", cpus: int = 0) -> Iterator[Backend]:
    """The backend a stage's config names, ready to run jobs; closed (a Ray instance it started
    shut down) on leaving.

    Open it before the stage writes anything: a missing Ray or an unreachable cluster is then a
    one-line error and nothing is written. ``cpus``: the size of a Ray instance started here
    (0: one CPU per core).
    """
    check_backend(backend, ray_address)
    if backend != RAY:
        yield LocalBackend()
        return

    ray_backend = RayBackend.connect(ray_address, cpus)
    try:
        yield ray_backend
    finally:
        ray_backend.close()
