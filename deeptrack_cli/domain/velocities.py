"""How a target velocity is drawn: uniform over the ranges, or one class of a table.

Collection, the stop-and-go commands and the continuous target's motion all draw through
these two functions, so the three draw the same numbers from the same stream.
"""

from __future__ import annotations

import numpy as np


def uniform_velocity(rng: np.random.Generator, v_range, w_range) -> np.ndarray:
    """[v, w] with v in (v_lo, v_hi] (the low end excluded: the target always moves) and w in [w_lo, w_hi]."""
    (v_lo, v_hi), (w_lo, w_hi) = v_range, w_range
    return np.array([v_hi - rng.uniform(0.0, v_hi - v_lo), rng.uniform(w_lo, w_hi)])


def class_velocity(rng: np.random.Generator, classes) -> np.ndarray:
    """One row of the class table, drawn uniformly."""
    return np.asarray(classes[int(rng.integers(len(classes)))], dtype=np.float64)
