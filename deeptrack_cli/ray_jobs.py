"""The Ray backend: a stage's jobs as Ray tasks, on a local Ray instance or a cluster.

A job is the same function the local backend runs. Where a Ray worker dies in the middle of a
job (a node lost, a process killed) Ray runs the job again; a job writes its shard under a
temporary name and renames it when whole, so the retry's shard equals an uninterrupted one.

Shards live on a shared path: the jobs write them into the stage's folder next to ``--out``
(a collection's ``.parts`` folder, a run folder), so ``--out`` must be on a file system every
node mounts at the same path. Before the first job, one probe task on every node reads a token
the driver wrote there, and a node that cannot is refused; every job checks the folder again,
for nodes that join later. A Ray instance the command started itself is this machine alone,
so it skips the probe. Progress messages come back through a small actor.

Tokens (Ray with token authentication): a head this command starts has a token of its own
(deeptrack_cli.ray_head), which the driver joins with; a cluster named by ``--ray-address`` is
joined with the token Ray finds on this machine (RAY_AUTH_TOKEN, RAY_AUTH_TOKEN_PATH or
``~/.ray/auth_token``), and where it finds none or a wrong one the command says so in one line.
"""

from __future__ import annotations

import logging
import os
import secrets
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from deeptrack_cli.configs.backend import RAY
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.ray_head import TOKEN_PATH_VARIABLE, TOKEN_VARIABLE, LocalHead, can_start_head, take_head
from deeptrack_cli.workers import set_sink

INSTALL_HINT = "pip install -e '.[ray]' (or pip install 'deeptrack-cli[ray]')"
RETRIES = 3  # runs of a job after its worker died
FLUSH_SECONDS = 0.5  # a job sends its progress messages in batches this far apart
PROBE_NAME = ".ray-shared-probe"
HEAD_START_SECONDS = 60.0  # the longest a local instance may take to accept the driver
DEFAULT_TOKEN_FILE = Path("~/.ray/auth_token")  # where Ray looks for a token last (and ray.init writes one)
_user_token: dict[str, str | None] | None = None  # Ray's token variables as they were before a head's replaced them


def import_ray():
    try:
        import ray
    except ImportError:
        raise UserInputError(f"--backend ray needs Ray, which is not installed; install the extra: {INSTALL_HINT}"
                             ) from None
    return ray


def check_reachable(address: str) -> None:
    """Refuse a HOST:PORT or ray://HOST:PORT address where nothing listens (Ray itself would retry for minutes)."""
    if address in ("", "auto"):
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        raise UserInputError(f"--ray-address {address!r} is not '', 'auto', HOST:PORT or ray://HOST:PORT")
    try:
        socket.create_connection((host, int(port)), timeout=5).close()
    except OSError as err:
        raise UserInputError(f"cannot reach the Ray cluster at {address} ({err.strerror or err}); start it with "
                             "`ray start --head` there, or fix --ray-address") from None


class RayBackend:
    """Jobs as Ray tasks (one CPU each unless a stage asks for more); Ray places them on every CPU
    the instance or cluster has."""

    name = RAY

    def __init__(self, ray, started: bool, head: LocalHead | None = None):
        self.ray = ray
        self.started = started  # this backend started the Ray instance, and shuts it down
        self.head = head  # the instance's own processes, where it started one as a head

    @classmethod
    def connect(cls, address: str, cpus: int) -> RayBackend:
        """Join Ray: the instance already running in this process, a new local one of ``cpus``
        CPUs (address ''), the cluster this machine belongs to ('auto') or a remote one."""
        ray = import_ray()
        check_reachable(address)
        if ray.is_initialized():
            return cls(ray, started=False)
        settings = {"include_dashboard": False, "log_to_driver": False, "logging_level": logging.WARNING}
        if not address and can_start_head():  # new, even beside a running cluster
            head = take_head(cpus)
            try:
                _use_token(head.token)
                _join_head(ray, head, settings)
            except BaseException:
                head.stop()
                raise
            return cls(ray, started=True, head=head)
        _use_token(None)  # the user's own token (a cluster's), not one a head of an earlier call left set
        try:
            if address:
                ray.init(address=address, **settings)
            else:
                ray.init(address="local", num_cpus=cpus or None, **settings)  # makes a token where none is
        except ConnectionError as err:  # Ray's AuthenticationError is a ConnectionError
            if _is_token_error(ray, err):
                raise UserInputError(missing_token_message(address)) from None
            raise UserInputError(f"cannot join the Ray cluster at --ray-address {address} ({err}); start one with "
                                 "`ray start --head`, or leave --ray-address empty for a local instance") from None
        return cls(ray, started=True)

    def close(self) -> None:
        if self.started:
            self.ray.shutdown()
        if self.head is not None:
            self.head.stop()

    def run(self, function: Callable, jobs: list[tuple], workers: int, on_message: Callable[[Any], None],
            shared: Path | None = None, cpus_per_job: int = 1) -> list[Any]:
        ray = self.ray
        if not jobs:
            return []
        if shared is not None and not self.started:  # an instance started here has this machine alone
            self._check_shared(Path(shared).resolve())
        largest = max((node.get("Resources", {}).get("CPU", 0) for node in ray.nodes() if node.get("Alive")), default=1)
        cpus_per_job = max(1, min(cpus_per_job, int(largest)))  # more than any node has would never start
        inbox = ray.remote(num_cpus=0)(_Inbox).remote()
        task = ray.remote(num_cpus=cpus_per_job, max_retries=RETRIES, retry_exceptions=False)(_run_job)
        shared_text = str(Path(shared).resolve()) if shared is not None else None
        refs = [task.remote(function, args, inbox, shared_text) for args in jobs]
        pending = list(refs)
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=len(pending), timeout=0.2)
                for message in ray.get(inbox.take.remote()):
                    on_message(message)
                for ref in ready:
                    _result(ray, ref)
            for message in ray.get(inbox.take.remote()):
                on_message(message)
            return [_result(ray, ref) for ref in refs]
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
            ray.kill(inbox)

    def _check_shared(self, folder: Path) -> None:
        """Refuse a cluster on which some node cannot see ``folder``: its shards would be lost."""
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        ray = self.ray
        token = secrets.token_hex(8)
        probe = folder / PROBE_NAME
        probe.write_text(token)
        try:
            nodes = [node for node in ray.nodes() if node.get("Alive") and node.get("Resources", {}).get("CPU")]
            looks = ray.remote(num_cpus=0)(_read_token)
            answers = ray.get([looks.options(scheduling_strategy=NodeAffinitySchedulingStrategy(
                node["NodeID"], soft=False)).remote(str(probe)) for node in nodes])
        finally:
            probe.unlink(missing_ok=True)
        blind = [node.get("NodeManagerAddress", node["NodeID"]) for node, seen in zip(nodes, answers, strict=True)
                 if seen != token]
        if blind:
            raise UserInputError(f"Ray node(s) {', '.join(blind)} cannot see {folder}, where the jobs write their "
                                 "shards; put --out on a file system every node mounts at the same path")


class _Inbox:
    """The progress messages of every job until the driver takes them (a Ray actor)."""

    def __init__(self) -> None:
        self.messages: list[Any] = []

    def put(self, messages: list[Any]) -> None:
        self.messages.extend(messages)

    def take(self) -> list[Any]:
        taken, self.messages = self.messages, []
        return taken


def _read_token(path: str) -> str | None:
    try:
        return Path(path).read_text()
    except OSError:
        return None


def _run_job(function: Callable, args: tuple, inbox, shared: str | None) -> Any:
    """One job in a Ray worker: ``report`` batched to the inbox, the last batch sent before returning."""
    import ray

    if shared is not None and not Path(shared).is_dir():
        raise UserInputError(f"this Ray node cannot see {shared}, where the jobs write their shards; "
                             "put --out on a file system every node mounts at the same path")
    batch: list[Any] = []
    sent = [time.monotonic()]

    def sink(message: Any) -> None:
        batch.append(message)
        if time.monotonic() - sent[0] > FLUSH_SECONDS:
            inbox.put.remote(batch.copy())
            batch.clear()
            sent[0] = time.monotonic()

    previous = set_sink(sink, worker=True)
    try:
        return function(*args)
    finally:
        set_sink(*previous)
        if batch:
            ray.get(inbox.put.remote(batch))


def _has_local_token() -> bool:
    """Whether this machine has a token source Ray would read (not whether it is the right token)."""
    if os.environ.get(TOKEN_VARIABLE):
        return True
    return Path(os.environ.get(TOKEN_PATH_VARIABLE) or DEFAULT_TOKEN_FILE).expanduser().is_file()


def missing_token_message(address: str) -> str:
    """The one line for a cluster that refused this machine's token, or the lack of one."""
    why = "this machine's token is not the cluster's" if _has_local_token() else "this machine has none"
    return (f"the Ray cluster at --ray-address {address} needs its auth token and {why}; copy the output of "
            "`ray get-auth-token` on its head node into ~/.ray/auth_token here (or set RAY_AUTH_TOKEN to it, or "
            "RAY_AUTH_TOKEN_PATH to a file holding it), or set RAY_AUTH_MODE=disabled if the cluster runs without "
            "tokens")


def _is_token_error(ray, err: BaseException) -> bool:
    """A token refused or missing (Ray before token authentication has no such error)."""
    auth_error = getattr(ray.exceptions, "AuthenticationError", None)
    return auth_error is not None and isinstance(err, auth_error)


def _use_token(token: str | None) -> None:
    """Make ``token`` this process's Ray token, or with None the user's token sources as they were,
    before ``ray.init`` (Ray is not running in this process then).

    Ray reads the token once and caches it, so the cache is dropped here. A head's token stays
    set after its instance is gone, agreeing with that cache, until the next connect sets another.
    """
    global _user_token
    if token is None and _user_token is None:
        return  # nothing of ours was set
    if _user_token is None:
        _user_token = {name: os.environ.get(name) for name in (TOKEN_VARIABLE, TOKEN_PATH_VARIABLE)}
    values = {TOKEN_VARIABLE: token, TOKEN_PATH_VARIABLE: None} if token is not None else _user_token
    for name, value in values.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value
    if token is None:
        _user_token = None
    try:
        from ray._raylet import AuthenticationTokenLoader
    except ImportError:  # a Ray without token authentication
        return
    AuthenticationTokenLoader.instance().reset_cache()


def _join_head(ray, head: LocalHead, settings: dict) -> None:
    """Connect to a head this command started, waiting while it comes up."""
    deadline = time.monotonic() + HEAD_START_SECONDS
    while True:
        try:
            ray.init(address=head.address, **settings)
            return
        except ConnectionError as err:
            if _is_token_error(ray, err):  # not one to wait out
                raise UserInputError("the local Ray instance refused the token made for it; report it with the "
                                     "output of `ray --version`, or join a running one with --ray-address auto"
                                     ) from None
            failure = head.failure()
            if failure is not None or time.monotonic() > deadline:
                why = failure or f"no answer in {HEAD_START_SECONDS:.0f} s"
                raise UserInputError(f"the local Ray instance did not start ({why}); check that `ray start --head` "
                                     "runs on this machine, or join a running one with --ray-address auto") from None
            time.sleep(0.1)


def _result(ray, ref) -> Any:
    """A task's value; a job's own error (a UserInputError above all) raised as it is."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as err:
        cause = getattr(err, "cause", None)
        if isinstance(cause, Exception):
            raise cause from None
        raise
