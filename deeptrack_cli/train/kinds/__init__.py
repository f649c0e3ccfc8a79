"""The two dataset kinds, pairs and episodes, and ``dataset_kind``: which one a file is, asked once."""

from __future__ import annotations

from pathlib import Path

from deeptrack_cli.formats import CONTINUOUS, STOP_AND_GO, file_kind_name
from deeptrack_cli.train.kinds.base import DatasetKind
from deeptrack_cli.train.kinds.episodes import EPISODE_KIND
from deeptrack_cli.train.kinds.pairs import PAIR_KIND

KINDS: dict[str, DatasetKind] = {STOP_AND_GO: PAIR_KIND, CONTINUOUS: EPISODE_KIND}


def dataset_kind(path: str | Path) -> DatasetKind:
    """The kind of the dataset at ``path``; a missing or unreadable file is a stop-and-go dataset (its reader says
    why)."""
    return KINDS[file_kind_name(path)]


__all__ = ["KINDS", "DatasetKind", "dataset_kind"]
