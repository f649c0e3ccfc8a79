"""The two modes: their names, the facts every config reads of them, and which one a dataset file was recorded in.

The house has two names for its two ways of running, in code, options, files and docs:
``stop-and-go`` (the paper's protocol: one robot moves at a time; its data are pairs) and
``continuous`` (both robots move at once, the camera at its rate; its data are episodes).
A stop-and-go dataset (`deeptrack collect`) and a continuous one (`collect --mode continuous`) say
which they are in their root's ``format`` attribute. Everything that only needs to tell them
apart asks ``file_kind_name`` here: this module imports h5py and nothing of the package, so the
config layer, relabelling and the baseline can ask without importing the dataset kinds
(``train/kinds/``), which decode, fit and score.

What the configs need to know of a mode (what `collect` records, what `train` and `track` run by
default, which scenarios and options a track run takes) is one ``Mode`` value here, asked of
``mode_of``; what the layers above do differently (record, track, train) is one object each at
their own seam (docs/architecture.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5py

from deeptrack_cli.errors import UserInputError

STOP_AND_GO, CONTINUOUS = "stop-and-go", "continuous"
MODES = (STOP_AND_GO, CONTINUOUS)
OLD_MODE_NAMES = {"pairs": STOP_AND_GO}  # `collect --mode pairs`, as it was spelt before, still reads
PAIRS_FORMAT = "deeptrack-pairs"  # the root's ``format`` attribute of a stop-and-go dataset
EPISODES_FORMAT = "deeptrack-episodes"  # ... of a continuous one


@dataclass(frozen=True)
class Mode:
    """What a mode is, as the configs read it: one value per mode, so that no config branches on the name."""

    name: str
    records_episodes: bool  # collect: whole episodes, each with its own settings, else pairs at positions
    default_preset: str  # train: the preset a dataset of this mode trains by default
    track_policies: tuple[str, ...]  # track: the policies run unless --policies says
    track_scenarios: tuple[str, ...]  # track: what the target may do, the default first
    scenario_line: str  # track --scenario-file: what one line holds
    drawn_worlds: bool  # track: --world and the object options apply


MODE_FACTS = {mode.name: mode for mode in (
    Mode(STOP_AND_GO, records_episodes=False, default_preset="cpu",
         track_policies=("oracle", "still", "visual-servo", "model"),
         track_scenarios=("classes", "uniform", "file"), scenario_line="v, w", drawn_worlds=False),
    Mode(CONTINUOUS, records_episodes=True, default_preset="follower",
         track_policies=("expert", "pose-feedback", "copy", "visual-servo", "still"),
         track_scenarios=("uniform", "classes", "circle", "figure8", "zigzag", "stop-go", "file"),
         scenario_line="t, v, w", drawn_worlds=True),
)}


def mode_of(name: str) -> Mode:
    """The mode ``name`` names (an old spelling read as today's); an unknown name is refused in one line."""
    found = MODE_FACTS.get(mode_name(name))
    if found is None:
        raise UserInputError(f"--mode {name!r} is unknown; use one of {', '.join(MODES)}")
    return found


def file_mode(path: str | Path) -> Mode:
    """The mode of the dataset at ``path`` (see ``file_kind_name``)."""
    return MODE_FACTS[file_kind_name(path)]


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
