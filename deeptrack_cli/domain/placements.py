"""The relative placements of the target ahead of the follower (the paper's 20 positions)."""

from __future__ import annotations

import numpy as np

from deeptrack_cli.errors import UserInputError


def placement_grid(forward: tuple[float, ...], lateral: tuple[float, ...]) -> list[tuple[float, float]]:
    """Every (forward, lateral) of the grid, nearest first, right to left."""
    return [(f, lat) for f in forward for lat in lateral]


def choose_placements(grid: list[tuple[float, float]], count: int) -> list[tuple[float, float]]:
    """``count`` placements spread evenly over the grid (all of it when count equals its size)."""
    if count < 1:
        raise UserInputError(f"--positions must be at least 1, got {count}")
    if count > len(grid):
        raise UserInputError(
            f"--positions {count} is more than the {len(grid)} placements of the grid; "
            f"use at most {len(grid)} or give more forward/lateral values"
        )
    picks = np.unique(np.linspace(0, len(grid) - 1, count).round().astype(int))
    return [grid[i] for i in picks]
