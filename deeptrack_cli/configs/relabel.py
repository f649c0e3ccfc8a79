"""The relabel stage: a stop-and-go dataset's labels recomputed for another class table, in a new file."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class RelabelConfig:
    """`deeptrack relabel`: every label the nearest class of the pair's stored velocity, for a new table."""

    data: str = "data/deeptrack.h5"  # stop-and-go dataset made by `deeptrack collect`, left as it is
    # the new class table: a shipped table (paper8, grid16, grid24, grid48) or a class file
    # (one 'v, w' a line, or JSON)
    classes: str | None = None
    out: str | None = None  # the relabelled dataset to write (its folders are created), never --data itself
    overwrite: bool = False  # replace an existing --out

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)
