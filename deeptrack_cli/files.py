"""Writing result files: parents created, every file written whole or not at all.

A file is written under a temporary name in its folder and renamed over the old one, so a
kill mid-write leaves the previous version intact and a reader never sees half a file.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import re
import secrets
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from deeptrack_cli.paths import check_outputs


def ensure_parent(path: str | Path) -> Path:
    """``path`` as a Path, its parent folders created (as a command's default output needs)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def check_output_file(path: str | Path, overwrite: bool, flag: str = "--out", inputs: dict | None = None) -> Path:
    """``path`` as a file a command may write: not a folder, under folders (made or makeable), writable,
    none of ``inputs`` (deeptrack_cli.paths.check_outputs). An existing file is refused unless ``overwrite``;
    nothing is created here."""
    check_outputs({flag: path}, inputs, overwrite)
    return Path(path)


WRITER_TAG = re.compile(r"\.(\d+)-[0-9a-f]{8}\.tmp")


def writer_tag() -> str:
    """A name part no other writer uses: the same file written by two processes at once (a job
    retried on another machine while the first run still goes) never shares a temporary file."""
    return f"{os.getpid()}-{secrets.token_hex(4)}"


def temporary_beside(path: Path) -> Path:
    """``path``'s temporary name for this writer; every such name ends in '.tmp'."""
    return path.with_name(f"{path.name}.{writer_tag()}.tmp")


def remove_stale_temporaries(path: str | Path) -> list[Path]:
    """Delete the temporary files of ``path`` left by writers that no longer run (killed mid-write).

    A temporary name carries its writer's process id (``writer_tag``); one whose process still runs
    is another writer at work and is kept. Returns what was removed.
    """
    path = Path(path)
    removed = []
    patterns = (f"{path.name}.*.tmp", f".{path.stem}.*.tmp{path.suffix}")
    for candidate in {c for pattern in patterns for c in path.parent.glob(pattern)}:
        if not _writer_runs(candidate.name):
            candidate.unlink(missing_ok=True)
            removed.append(candidate)
    return removed


def _writer_runs(name: str) -> bool:
    """Whether the process named in a temporary file's writer tag (``<pid>-<hex>``) still runs."""
    tag = WRITER_TAG.search(name)
    if tag is None:
        return True  # not a name this module made: left alone
    try:
        os.kill(int(tag.group(1)), 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed to ``path`` when the block ends well.

    The temporary name keeps the suffix, so writers that choose a format by it (OpenCV, matplotlib) work.
    """
    path = ensure_parent(path)
    tmp = path.with_name(f".{path.stem}.{writer_tag()}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_hdf5(path: str | Path) -> Iterator[Path]:
    """A temporary path for an HDF5 file that replaces ``path`` once synced to disk.

    h5py writes the file itself, so it is synced here before the rename: a crash never
    leaves a renamed but unwritten file. A block that raises leaves no temporary file behind.
    """
    path = ensure_parent(path)
    tmp = temporary_beside(path)
    try:
        yield tmp
        with open(tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_text(path: str | Path, text: str) -> None:
    with atomic_path(path) as tmp, open(tmp, "w") as handle:
        handle.write(text)
        handle.flush()
        os.fsync(handle.fileno())


def write_json(path: str | Path, payload: Any) -> None:
    """JSON with two-space indents; numpy arrays and other objects written as lists or text."""
    write_text(path, json.dumps(payload, indent=2, default=_plain))


def write_csv(path: str | Path, rows: Iterable[dict | list], fieldnames: list[str] | None = None) -> None:
    """Dict rows under ``fieldnames`` (default: the first row's keys), or list rows as they are."""
    rows = list(rows)
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as handle:
        if rows and isinstance(rows[0], dict):
            writer = csv.DictWriter(handle, fieldnames=fieldnames or list(rows[0]))
            writer.writeheader()
        else:
            writer = csv.writer(handle)
        writer.writerows(rows)


def _plain(value: Any) -> Any:
    return value.tolist() if hasattr(value, "tolist") else str(value)
