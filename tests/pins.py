"""Stored fingerprints of results, one set per numeric platform.

numpy picks its vector kernels by the processor (AVX-512 or AVX2 on x86-64), and their
last-bit differences change closed-loop figures, so a result is pinned bit for bit per
platform. A platform without pins skips the check; the pin files say how to add them.
"""

from __future__ import annotations

import hashlib
import json
import platform
from pathlib import Path

import h5py
import numpy as np
import pytest

PIN_FOLDER = Path(__file__).parent / "data"


def numeric_platform() -> str:
    """The machine's architecture and the widest vector kernels numpy dispatches to."""
    from numpy._core._multiarray_umath import __cpu_features__ as features

    widest = next((name for name in ("AVX512_SKX", "AVX512F", "AVX2") if features.get(name)), "baseline")
    return f"{platform.machine()}-{widest.lower()}"


class PlatformPins(dict):
    """One platform's pins; a result with no pin on this platform skips, naming the file to add it to."""

    def __init__(self, pinned: dict[str, str], file_name: str):
        super().__init__(pinned)
        self.file_name = file_name

    def __missing__(self, key: str) -> str:
        pytest.skip(f"no pin {key!r} for {numeric_platform()} in tests/data/{self.file_name} "
                    "(made on the other platforms; add it on a machine of this one)")


def pins(file_name: str) -> PlatformPins:
    """This platform's pins in ``tests/data/<file_name>``; skips when it has none."""
    stored = json.loads((PIN_FOLDER / file_name).read_text())
    mine = stored["platforms"].get(numeric_platform())
    if mine is None:
        pytest.skip(f"no pins for {numeric_platform()} in tests/data/{file_name} "
                    f"(known: {', '.join(stored['platforms'])})")
    return PlatformPins(mine, file_name)


def file_hash(path: Path, group_name: str, with_attrs: bool = False, leave_out: tuple[str, ...] = ()) -> str:
    """Every dataset of every group under ``group_name`` (and, ``with_attrs``, every attribute), bytes as stored;
    ``leave_out``: datasets added to the format after the pin was made (the pin covers what the file held then)."""
    digest = hashlib.sha256()
    with h5py.File(path, "r") as handle:
        group = handle[group_name]
        for name in sorted(group):
            for dataset in sorted(set(group[name]) - set(leave_out)):
                digest.update(f"{name}/{dataset}".encode())
                digest.update(np.ascontiguousarray(group[name][dataset][()]).tobytes())
            if with_attrs:
                for key in sorted(group[name].attrs):
                    digest.update(f"{name}@{key}={group[name].attrs[key]!r}".encode())
    return digest.hexdigest()
