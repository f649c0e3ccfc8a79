"""Velocity class tables: the paper's 8 classes by default, any set from a file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from deeptrack_cli.data.vw_lines import parse_vw_lines, read_text_file
from deeptrack_cli.errors import UserInputError

# docs/protocol.md §5: every class the paper's text names, symmetric in w. Rows are [v, w].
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
    text = read_text_file(path, "class file")
    if text.lstrip().startswith("["):
        try:
            return np.asarray(json.loads(text), dtype=np.float64)
        except (ValueError, TypeError, RecursionError) as err:
            first = str(err).splitlines()[0][:120] if str(err) else type(err).__name__
            raise UserInputError(f"class file {path}: not a JSON list of [v, w] pairs ({first})") from None
    return parse_vw_lines(path, "class file", text)
