"""Folds of whole positions (design.md "Folds"), written to a file every run can name."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from deeptrack_cli.errors import UserInputError

SPLIT_FORMAT = "deeptrack-split"


def make_folds(positions: list[str], folds: int, seed: int) -> list[list[str]]:
    """A seeded shuffle of the positions cut into ``folds`` folds of (near) equal size."""
    if folds < 2:
        raise UserInputError(f"--folds must be at least 2, got {folds}")
    if folds > len(positions):
        raise UserInputError(f"--folds {folds} is more than the {len(positions)} positions of the dataset; "
                             f"use at most {len(positions)}")
    order = np.random.default_rng(seed).permutation(len(positions))
    return [sorted(positions[i] for i in chunk) for chunk in np.array_split(order, folds)]


def split_payload(positions: list[str], folds: int, seed: int, dataset: str, fingerprint: str) -> dict:
    return {
        "format": SPLIT_FORMAT, "version": 1, "dataset": dataset, "fingerprint": fingerprint,
        "seed": seed, "folds": make_folds(positions, folds, seed),
    }


def load_split(path: str | Path, fingerprint: str) -> dict:
    """Read a split file and make sure it was made for the dataset with ``fingerprint``."""
    path = Path(path)
    try:
        payload = json.loads(path.read_text())
    except FileNotFoundError:
        raise UserInputError(f"split file {path} does not exist; make one with `deeptrack split`") from None
    except ValueError:
        raise UserInputError(f"split file {path} is not JSON; make it again with `deeptrack split`") from None
    if not isinstance(payload, dict) or payload.get("format") != SPLIT_FORMAT:
        raise UserInputError(f"{path} is not a deeptrack split file")
    if payload.get("fingerprint") != fingerprint:
        raise UserInputError(f"split file {path} was made for another dataset (fingerprint "
                             f"{payload.get('fingerprint')}, this one {fingerprint}); run `deeptrack split` again")
    return payload
