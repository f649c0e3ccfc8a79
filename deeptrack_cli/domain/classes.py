"""Velocity class tables: the paper's 8 classes by default, a shipped table by name, any set from a file."""

from __future__ import annotations

import json
import re
from importlib import resources
from pathlib import Path

import numpy as np

from deeptrack_cli.domain.vw_lines import parse_vw_lines, read_text_file
from deeptrack_cli.errors import UserInputError

# docs/protocol.md §5: every class the paper's text names, symmetric in w. Rows are [v, w].
PAPER_CLASSES: tuple[tuple[float, float], ...] = (
    (0.2, -0.2), (0.2, 0.0), (0.2, 0.2),
    (0.4, -0.3), (0.4, 0.3),
    (0.5, -0.2), (0.5, 0.0), (0.5, 0.2),
)


# The tables that ship with deeptrack: class_tables/NAME.txt, a '#' header saying what each is.
TABLES_PACKAGE = "deeptrack_cli.class_tables"

# A stored velocity is float32, the command it was labelled from float64: the rounding moves it by
# under 2e-8 per component, enough to carry a velocity that close to the border of two classes
# across it. A label whose class is this much farther than the nearest still counts as nearest.
LABEL_TOLERANCE = 1e-6


def class_distances(table: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """(N, K) Euclidean distances in (v, w) from each velocity to each class."""
    velocity = np.atleast_2d(np.asarray(velocity, dtype=np.float64))
    return np.linalg.norm(velocity[:, None, :] - np.asarray(table, dtype=np.float64)[None, :, :], axis=2)


def nearest_class(table: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """Index of the class nearest to each velocity (Euclidean in (v, w)), as the paper labels."""
    return class_distances(table, velocity).argmin(axis=1)


def mislabelled(table: np.ndarray, velocity: np.ndarray, labels: np.ndarray,
                tolerance: float = LABEL_TOLERANCE) -> np.ndarray:
    """Indices of the pairs whose label is not a nearest class of their velocity.

    A tie, or a velocity within ``tolerance`` of one, has two right labels: the collector's
    (from the float64 command) and ``nearest_class`` of the stored float32 velocity may differ.
    """
    distances = class_distances(table, velocity)
    labels = np.asarray(labels, dtype=np.int64)
    own = distances[np.arange(len(labels)), labels]
    return np.flatnonzero(own > distances.min(axis=1, initial=np.inf) + tolerance)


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


def shipped_tables() -> tuple[str, ...]:
    """The names of the shipped class tables, fewest classes first: paper8, grid16, ..."""
    names = [entry.name.removesuffix(".txt") for entry in resources.files(TABLES_PACKAGE).iterdir()
             if entry.name.endswith(".txt")]
    return tuple(sorted(names, key=lambda name: (int(re.sub(r"\D", "", name) or 0), name)))


def load_shipped_table(name: str) -> np.ndarray:
    """The rows of the shipped table ``name`` (one of ``shipped_tables()``)."""
    if name not in shipped_tables():
        raise UserInputError(f"class table {name!r} is not shipped; use one of {', '.join(shipped_tables())}")
    text = resources.files(TABLES_PACKAGE).joinpath(f"{name}.txt").read_text(encoding="utf-8")
    return parse_vw_lines(name, "class table", text)


def load_class_file(source: str | Path) -> np.ndarray:
    """Read a class table: a shipped table's name, JSON ``[[v, w], ...]``, or text with one ``v, w`` a line.

    A text ``source`` that is a shipped table's name (``paper8``, ``grid16``, ...) is that table,
    even beside a file of that name (write ``./grid16`` for the file); a Path is always a file.
    In a text file, blank lines and lines starting with ``#`` are skipped, as is a ``v,w`` header.
    """
    if isinstance(source, str) and source in shipped_tables():
        return load_shipped_table(source)
    path = Path(source)
    if not path.is_file():
        raise UserInputError(f"class file {path} does not exist; pass a shipped table "
                             f"({', '.join(shipped_tables())}) or a file with one 'v, w' per line")
    text = read_text_file(path, "class file")
    if text.lstrip().startswith("["):
        try:
            return np.asarray(json.loads(text), dtype=np.float64)
        except (ValueError, TypeError, RecursionError) as err:
            first = str(err).splitlines()[0][:120] if str(err) else type(err).__name__
            raise UserInputError(f"class file {path}: not a JSON list of [v, w] pairs ({first})") from None
    return parse_vw_lines(path, "class file", text)
