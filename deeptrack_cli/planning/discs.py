"""A square floor of round obstacles (``DiscRoom``: the room's truth is one), answered row by row of points.

The planner asks a tick's clearances and sight lines at thousands of points, most of them far from
every obstacle. Its points lie in rows (points.py), and a row whose box stays farther from an
obstacle than the distances that cost anything skips that obstacle: only the rows near it are
measured, by the room's own formulas (``envs/steering.py``'s ``Room.clearances`` and
``Room.sight_is_clear``, operation for operation), so every figure that costs is the same.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Protocol, TypeGuard

import numpy as np

SLACK = 0.01  # m a row is kept beyond the distances that cost: float32 roundings are micrometres


class DiscRoom(Protocol):
    """A map whose free distance is ``half - max(|x|, |y|)`` to the walls and ``hypot - radius`` to each obstacle,
    and whose sight lines only the obstacles block."""

    half: float
    obstacles: tuple[tuple[float, float, float], ...]  # (x, y, radius)


def is_disc_room(map: object) -> TypeGuard[DiscRoom]:
    """Whether ``map`` is a ``DiscRoom`` (by its attributes: a protocol's isinstance costs more than a tick's row)."""
    return hasattr(map, "half") and hasattr(map, "obstacles")


@dataclass(frozen=True)
class Rows:
    """The points' rows (``row_length`` (R,) points each, one after another) and the box each row's points lie in."""

    row_length: np.ndarray
    low_x: np.ndarray
    high_x: np.ndarray
    low_y: np.ndarray
    high_y: np.ndarray

    @classmethod
    def of(cls, x: np.ndarray, y: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> Rows:
        """The rows from flat index ``starts`` (R,), ``lengths`` (R,) points each, of the points ``x``, ``y``."""
        return cls(lengths, np.minimum.reduceat(x, starts), np.maximum.reduceat(x, starts),
                   np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts))

    def with_points(self, x: np.ndarray, y: np.ndarray) -> Rows:
        """The rows' boxes grown to hold one more point per row (``x``, ``y`` (R,))."""
        return Rows(self.row_length, np.minimum(self.low_x, x), np.maximum(self.high_x, x),
                    np.minimum(self.low_y, y), np.maximum(self.high_y, y))

    def gap(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """(R, K) how far each row's box is from each place (``x``, ``y`` (K,)) along x or y, whichever is more:
        never more than the distance from any of the row's points."""
        low_x, high_x, low_y, high_y = (b[:, None] for b in (self.low_x, self.high_x, self.low_y, self.high_y))
        return np.maximum(np.maximum(low_x - x, x - high_x), np.maximum(low_y - y, y - high_y))

    def points(self, rows: np.ndarray) -> np.ndarray:
        """The flat index of every point in the rows ``rows`` (R,) marks."""
        return np.flatnonzero(np.repeat(rows, self.row_length))


def near_discs(room: DiscRoom, rows: Rows, reach: float) -> np.ndarray:
    """(R, K) whether a row's box comes within ``reach`` (plus ``SLACK``) of each obstacle's edge."""
    if not room.obstacles:
        return np.zeros((len(rows.low_x), 0), dtype=bool)
    discs = _discs(room.obstacles)
    return rows.gap(discs[0], discs[1]) - discs[2] < reach + SLACK


@lru_cache(maxsize=64)
def _discs(obstacles: tuple[tuple[float, float, float], ...]) -> np.ndarray:
    """(3, K) the obstacles' x, y and radius (a room's obstacles do not change: made once per room)."""
    return np.asarray(obstacles, dtype=np.float64).T.copy()


def clearances(room: DiscRoom, points: np.ndarray, rows: Rows, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """The points (``points`` (2 or more, P): x, y) whose free distance may be under ``reach``, by their flat index,
    and their free distance as ``Room.clearances`` gives it (every other point's is ``reach`` or more)."""
    extent = np.maximum(np.maximum(-rows.low_x, rows.high_x), np.maximum(-rows.low_y, rows.high_y))
    near = near_discs(room, rows, reach)
    kept = (extent > room.half - reach - SLACK) | near.any(axis=1)
    index = rows.points(kept)
    xs, ys = np.take(points[:2], index, axis=1)
    free = room.half - np.maximum(np.abs(xs), np.abs(ys))
    for k, ((ox, oy, radius), measured) in enumerate(zip(room.obstacles, near.any(axis=0), strict=True)):
        if measured:
            at = np.flatnonzero(np.repeat(near[kept, k], rows.row_length[kept]))
            free[at] = np.minimum(free[at], np.hypot(xs[at] - ox, ys[at] - oy) - radius)
    return index, free


def hidden(room: DiscRoom, x: np.ndarray, y: np.ndarray, segments: np.ndarray, rows: Rows,
           margin: float = 0.0) -> np.ndarray:
    """(P,) whether an obstacle (grown by ``margin``) stands on the segment from each point along ``segments``
    (2, P), as ``~Room.sight_is_clear`` gives it; ``rows`` boxes must hold the segments' ends too."""
    blocked = np.zeros(len(x), dtype=bool)
    near = near_discs(room, rows, margin)
    for k, ((ox, oy, radius), measured) in enumerate(zip(room.obstacles, near.any(axis=0), strict=True)):
        if measured:
            at = rows.points(near[:, k])
            sx, sy = np.take(segments, at, axis=1)
            blocked[at] |= ~_sight_is_clear(x[at], y[at], sx, sy, ox, oy, radius + margin)
    return blocked


def _sight_is_clear(ex: np.ndarray, ey: np.ndarray, sx: np.ndarray, sy: np.ndarray, ox: float, oy: float,
                    limit: float) -> np.ndarray:
    """Whether the segments from (``ex``, ``ey``) along (``sx``, ``sy``) keep ``limit`` from (``ox``, ``oy``)."""
    length2 = np.maximum(sx ** 2 + sy ** 2, 1e-12)
    u = np.clip(((ox - ex) * sx + (oy - ey) * sy) / length2, 0, 1)
    return np.hypot(ex + u * sx - ox, ey + u * sy - oy) >= limit
