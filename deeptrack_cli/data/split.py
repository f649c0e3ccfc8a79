"""Folds of whole positions (docs/protocol.md §8), written to a file every run can name."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.streams import stream

SPLIT_FORMAT = "deeptrack-split"


def make_folds(positions: list[str], folds: int, seed: int) -> list[list[str]]:
    """A seeded shuffle of the positions cut into ``folds`` folds of (near) equal size."""
    if folds < 2:
        raise UserInputError(f"--folds must be at least 2, got {folds}")
    if folds > len(positions):
        raise UserInputError(f"--folds {folds} is more than the {len(positions)} positions of the dataset; "
                             f"use at most {len(positions)}")
    order = stream(seed).permutation(len(positions))
    return [sorted(positions[i] for i in chunk) for chunk in np.array_split(order, folds)]


def split_payload(positions: list[str], folds: int, seed: int, dataset: str, fingerprint: str) -> dict:
    return {
        "format": SPLIT_FORMAT, "version": 1, "dataset": dataset, "fingerprint": fingerprint,
        "seed": seed, "folds": make_folds(positions, folds, seed),
    }


def split_for(names: list[str], fingerprint: str, dataset: str, split: str | None, folds: int,
              seed: int) -> dict:
    """The folds a run uses: those of the split file ``split``, checked against the dataset, or
    ``folds`` folds cut from ``names`` by ``seed`` (what `deeptrack split` would write)."""
    if split:
        return load_split(split, fingerprint, names)
    return split_payload(names, folds, seed, dataset, fingerprint)


def load_split(path: str | Path, fingerprint: str, positions: list[str] | None = None) -> dict:
    """Read a split file and make sure it was made for the dataset with ``fingerprint``.

    The folds must be at least two non-empty lists of position names, none in two folds;
    given the dataset's ``positions``, every name must be one of them.
    """
    path = Path(path)
    again = "make it again with `deeptrack split`"
    if not path.is_file():
        raise UserInputError(f"split file {path} does not exist; make one with `deeptrack split`")
    try:
        payload = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise UserInputError(f"split file {path} cannot be read ({err.strerror or err}); {again}") from None
    except (ValueError, RecursionError):  # UnicodeDecodeError is a ValueError too
        raise UserInputError(f"split file {path} is not JSON; {again}") from None
    if not isinstance(payload, dict) or payload.get("format") != SPLIT_FORMAT:
        raise UserInputError(f"{path} is not a deeptrack split file; {again}")
    if payload.get("fingerprint") != fingerprint:
        raise UserInputError(f"split file {path} was made for another dataset (fingerprint "
                             f"{payload.get('fingerprint')}, this one {fingerprint}); run `deeptrack split` again")
    folds = payload.get("folds")
    if not (isinstance(folds, list) and len(folds) >= 2
            and all(isinstance(fold, list) and fold and all(isinstance(p, str) for p in fold) for fold in folds)):
        raise UserInputError(f"split file {path}: 'folds' must be a list of at least 2 non-empty lists of "
                             f"position names; {again}")
    seen: dict[str, int] = {}
    for k, fold in enumerate(folds, start=1):
        for name in fold:
            if name in seen:
                raise UserInputError(f"split file {path}: position {name} is in fold {seen[name]} and fold {k}; "
                                     f"{again}")
            seen[name] = k
    if positions is not None:
        unknown = sorted(set(seen) - set(positions))
        if unknown:
            raise UserInputError(f"split file {path} names positions {', '.join(unknown)} that the dataset does "
                                 f"not have (it has {', '.join(sorted(positions))}); {again}")
    return payload
