"""What the target does in an episode: seeded class or uniform commands, or a scripted file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deeptrack_cli.errors import UserInputError


def held_commands(rng: np.random.Generator, steps: int, hold: tuple[int, int], draw) -> np.ndarray:
    """Commands from ``draw(rng)``, each held for a random number of steps in ``hold``."""
    out = []
    while len(out) < steps:
        command = draw(rng)
        out += [command] * int(rng.integers(hold[0], hold[1] + 1))
    return np.asarray(out[:steps], dtype=np.float64)


def class_commands(rng, steps: int, classes: np.ndarray, hold: tuple[int, int]) -> np.ndarray:
    return held_commands(rng, steps, hold, lambda r: classes[int(r.integers(len(classes)))])


def uniform_commands(rng, steps: int, v_range, w_range, hold: tuple[int, int]) -> np.ndarray:
    (v_lo, v_hi), (w_lo, w_hi) = v_range, w_range
    return held_commands(rng, steps, hold,
                         lambda r: np.array([v_hi - r.uniform(0, v_hi - v_lo), r.uniform(w_lo, w_hi)]))


def load_scenario_file(path: str | Path, v_range, w_range) -> np.ndarray:
    """Per-step 'v, w' lines ('#' comments and blank lines skipped), checked against the ranges."""
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"scenario file {path} does not exist; write one 'v, w' a line")
    rows = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line or line.replace(" ", "").lower() == "v,w":
            continue
        try:
            values = [float(x) for x in line.replace(",", " ").split()]
        except ValueError:
            values = []
        if len(values) != 2:
            raise UserInputError(f"scenario file {path}, line {number}: expected 'v, w', got {line!r}")
        v, w = values
        if not (v_range[0] <= v <= v_range[1] and w_range[0] <= w <= w_range[1]):
            raise UserInputError(f"scenario file {path}, line {number}: [{v}, {w}] is outside "
                                 f"v in [{v_range[0]}, {v_range[1]}], w in [{w_range[0]}, {w_range[1]}]")
        rows.append(values)
    if not rows:
        raise UserInputError(f"scenario file {path} has no 'v, w' lines")
    return np.asarray(rows, dtype=np.float64)
