"""Velocity class tables: the paper's 8 classes by default, any set from a file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from deeptrack_cli.errors import UserInputError

# design.md section 2: every class the paper's text names, symmetric in w. Rows are [v, w].
PAPER_CLASSES: tuple[tuple[float, float], ...] = (
    (0.2, -0.2), (0.2, 0.0), (0.2, 0.2),
    (0.4, -0.3), (0.4, 0.3),
    (0.5, -0.2), (0.5, 0.0), (0.5, 0.2),
)


def nearest_class(table: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Index of the class nearest to each velocity (Euclidean in (v, w)), as the paper labels."""
    velocity = np.atleast_2d(np.asarray(velocity, dtype=np.float64))
    distances = np.linalg.norm(velocity[:, None, :] - np.asarray(table)[None, :, :], axis=2)
    return distances.argmin(axis=1)


def validate_table(table: np.ndarray, v_range: tuple[float, float], w_range: tuple[float, float],
                   source: str = "class table") -> np.ndarray:
    """The table as a (K, 2) float64 array, or a UserInputError naming what is wrong."""
    table = np.asarray(table, dtype=np.float64)
    if table.ndim != 2 or table.shape[1] != 2 or len(table) < 2:
        raise UserInputError(f"{source}: needs at least 2 rows of 'v, w'; got shape {table.shape}")
    if not np.all(np.isfinite(table)):
        raise UserInputError(f"{source}: contains a value that is not a finite number")
    (v_lo, v_hi), (w_lo, w_hi) = v_range, w_range
    for k, (v, w) in enumerate(table):
        if not (v_lo < v <= v_hi + 1e-9 and w_lo - 1e-9 <= w <= w_hi + 1e-9):
            raise UserInputError(
                f"{source}: class {k} = [{v}, {w}] is outside v in ({v_lo}, {v_hi}], w in [{w_lo}, {w_hi}]"
            )
    if len(np.unique(table.round(9), axis=0)) != len(table):
        raise UserInputError(f"{source}: two classes have the same velocity")
    return table


def load_class_file(path: str | Path) -> np.ndarray:
    """Read a class table: JSON ``[[v, w], ...]`` or text with one ``v, w`` (or ``v w``) a line.

    Blank lines and lines starting with ``#`` are skipped, as is a ``v,w`` header.
    """
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"class file {path} does not exist; pass a file with one 'v, w' per line")
    text = path.read_text()
    if text.lstrip().startswith("["):
        try:
            return np.asarray(json.loads(text), dtype=np.float64)
        except (ValueError, TypeError) as err:
            raise UserInputError(f"class file {path}: not a JSON list of [v, w] pairs ({err})") from None
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line or line.replace(" ", "").lower() in ("v,w", "vw"):
            continue
        parts = line.replace(",", " ").split()
        try:
            values = [float(x) for x in parts]
        except ValueError:
            values = []
        if len(values) != 2:
            raise UserInputError(f"class file {path}, line {number}: expected 'v, w', got {line!r}")
        rows.append(values)
    return np.asarray(rows, dtype=np.float64).reshape(-1, 2)
