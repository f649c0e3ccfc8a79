"""The two modes by name, and which one a dataset file was recorded in (its format attribute, read once).

The house has two names for its two ways of running, in code, options, files and docs:
``stop-and-go`` (the paper's protocol: one robot moves at a time; its data are pairs) and
``continuous`` (both robots move at once, the camera at its rate; its data are episodes).
A stop-and-go dataset (`deeptrack collect`) and a continuous one (`collect --mode continuous`) say
which they are in their root's ``format`` attribute. Everything that only needs to tell them
apart asks ``file_kind_name`` here: this module imports h5py and nothing of the package, so the
config layer, relabelling and the baseline can ask without importing the dataset kinds
(``train/kinds/``), which decode, fit and score.
"""

from __future__ import annotations

from pathlib import Path

import h5py

from deeptrack_cli.errors import UserInputError

STOP_AND_GO, CONTINUOUS = "stop-and-go", "continuous"
MODES = (STOP_AND_GO, CONTINUOUS)
OLD_MODE_NAMES = {"pairs": STOP_AND_GO}  # `collect --mode pairs`, as it was spelt before, still reads
PAIRS_FORMAT = "deeptrack-pairs"  # the root's ``format`` attribute of a stop-and-go dataset
EPISODES_FORMAT = "deeptrack-episodes"  # ... of a continuous one


def file_kind_name(path: str | Path) -> str:
    """The mode a dataset file was recorded in: 'continuous' for an HDF5 file in the continuous format,
    'stop-and-go' for anything else.

    A missing or unreadable file is a stop-and-go dataset here, so that opening it gives the pair
    reader's clear error.
    """
    try:
        with h5py.File(path, "r") as handle:
            return CONTINUOUS if handle.attrs.get("format") == EPISODES_FORMAT else STOP_AND_GO
    except (OSError, ValueError):
        return STOP_AND_GO


def mode_name(value: str) -> str:
    """The mode ``value`` names, an old spelling read as today's (anything else is left for the checks)."""
    return OLD_MODE_NAMES.get(value, value)


def require_mode(path: str | Path, mode: str, what: str, fix: str) -> None:
    """Refuse a dataset recorded in the other mode: ``what`` (e.g. 'the baseline') takes ``mode``'s; ``fix`` says
    what to give instead. The one place a stage that reads one mode's data asks a file its mode."""
    found = file_kind_name(path)
    if found != mode:
        raise UserInputError(f"{what} takes a {mode} dataset; {path} is a {found} one ({fix})")
