"""Where a stage's parallel jobs run: the two backends and the check of a stage's choice.

Every config with parallel jobs (collect, track, dagger, cv) has the same two fields,
``backend`` and ``ray_address``, with the defaults below; both are run-only: they change where
a job runs, never what it makes.
"""

from __future__ import annotations

from deeptrack_cli.configs.checks import require, require_choice

LOCAL = "local"  # spawned processes on this machine (deeptrack_cli.workers)
RAY = "ray"  # Ray tasks on a local Ray instance or a cluster (deeptrack_cli.ray_jobs)
BACKENDS = (LOCAL, RAY)
BACKEND_FIELDS = ("backend", "ray_address")  # the run-only fields every such config has


def check_backend(backend: str, ray_address: str) -> None:
    """Refuse an unknown backend, or a Ray address given to the local one."""
    require_choice(backend, BACKENDS, "--backend")
    require(not ray_address or backend == RAY,
            f"--ray-address {ray_address!r} needs --backend ray; add it or leave --ray-address out")
