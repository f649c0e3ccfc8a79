"""The two dataset file formats by name, and which kind of dataset a file is (its format attribute, read once).

A pair dataset (`deeptrack collect`) and an episode dataset (`collect --mode continuous`) say
which they are in their root's ``format`` attribute. Everything that only needs to tell them
apart asks ``file_kind_name`` here: this module imports h5py and nothing of the package, so the
config layer, relabelling and the baseline can ask without importing the dataset kinds
(``train/kinds/``), which decode, fit and score.
"""

from __future__ import annotations

from pathlib import Path

import h5py

PAIRS = "pairs"  # the kind's name: a pair dataset
EPISODES = "episodes"  # the kind's name: a continuous (episode) dataset
PAIRS_FORMAT = "deeptrack-pairs"  # the root's ``format`` attribute of a pair dataset
EPISODES_FORMAT = "deeptrack-episodes"  # ... of a continuous one


def file_kind_name(path: str | Path) -> str:
    """'episodes' for an HDF5 file in the continuous format, 'pairs' for anything else.

    A missing or unreadable file is a pair dataset here, so that opening it gives the pair
    reader's clear error.
    """
    try:
        with h5py.File(path, "r") as handle:
            return EPISODES if handle.attrs.get("format") == EPISODES_FORMAT else PAIRS
    except (OSError, ValueError):
        return PAIRS
