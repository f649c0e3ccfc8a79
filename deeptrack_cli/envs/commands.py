"""What the target does in a stop-and-go episode: seeded class or uniform commands, or a scripted file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deeptrack_cli.domain.velocities import class_velocity, uniform_velocity
from deeptrack_cli.domain.vw_lines import parse_vw_lines
from deeptrack_cli.errors import UserInputError


def held_commands(rng: np.random.Generator, steps: int, hold: tuple[int, int], draw) -> np.ndarray:
    """Commands from ``draw(rng)``, each held for a random number of steps in ``hold``."""
    out = []
    while len(out) < steps:
        command = draw(rng)
        out += [command] * int(rng.integers(hold[0], hold[1] + 1))
    return np.asarray(out[:steps], dtype=np.float64)


def class_commands(rng, steps: int, classes: np.ndarray, hold: tuple[int, int]) -> np.ndarray:
    return held_commands(rng, steps, hold, lambda r: class_velocity(r, classes))


def uniform_commands(rng, steps: int, v_range, w_range, hold: tuple[int, int]) -> np.ndarray:
    return held_commands(rng, steps, hold, lambda r: uniform_velocity(r, v_range, w_range))


def load_scenario_file(path: str | Path, v_range, w_range) -> np.ndarray:
    """Per-step 'v, w' lines ('#' comments and blank lines skipped), checked against the ranges."""
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"scenario file {path} does not exist; write one 'v, w' a line")

    def within(v: float, w: float) -> str | None:
        if v_range[0] <= v <= v_range[1] and w_range[0] <= w <= w_range[1]:
            return None
        return (f"[{v}, {w}] is outside v in [{v_range[0]}, {v_range[1]}], "
                f"w in [{w_range[0]}, {w_range[1]}]")

    rows = parse_vw_lines(path, "scenario file", check=within)
    if not len(rows):
        raise UserInputError(f"scenario file {path} has no 'v, w' lines")
    return rows
