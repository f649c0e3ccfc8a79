"""Which sighting is which track's: the gate's cost of every pair, and the optimal assignment within the gate.

A frame shows several look-alike robots, so each sighting is not simply given to the nearest
track: taken greedily, nearest first, a sighting between two tracks can go to the wrong one and
leave the other with nothing near enough. The cost of a pair is the gate's: the squared
Mahalanobis distance in (distance, bearing) between the
track's predicted position and the sighting, over the spread of both; ``assign`` minimises the
total cost with ``scipy.optimize.linear_sum_assignment``, a pair beyond the gate never being
assigned. The distance alone favours the track least sure of where it is (a wide spread makes
any sighting near); ``likelihood_costs`` adds the log-determinant of the spread, so a pair costs
its negative log-likelihood, as probabilistic data association weighs it, the gate still on the
distance. ``box_overlap`` (intersection over union) matches a target chosen by its box.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

from deeptrack_cli.perception.record import Box

FORBIDDEN = 1e9  # the cost put on a pair beyond the gate: the assignment takes one only when nothing else is left


def gate_costs(track_polar: np.ndarray, track_covariances: np.ndarray, sighting_polar: np.ndarray,
               sighting_covariances: np.ndarray) -> np.ndarray:
    """(K, N) squared Mahalanobis distances nu' (P_k + R_n)^-1 nu of N sightings from K tracks' predictions.

    ``track_polar`` (K, 2) and ``sighting_polar`` (N, 2) are (distance m, bearing rad); the covariances
    (K, 2, 2) and (N, 2, 2) are over the same; the bearing's difference is wrapped to (-pi, pi].
    """
    return _distances(track_polar, track_covariances, sighting_polar, sighting_covariances)[0]


def likelihood_costs(track_polar: np.ndarray, track_covariances: np.ndarray, sighting_polar: np.ndarray,
                     sighting_covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, N) the gate's squared Mahalanobis distances (``gate_costs``) and (K, N) each pair's negative
    log-likelihood up to a constant: that distance plus log det (P_k + R_n)."""
    gated, determinant = _distances(track_polar, track_covariances, sighting_polar, sighting_covariances)
    return gated, gated + np.log(determinant)


def _distances(track_polar: np.ndarray, track_covariances: np.ndarray, sighting_polar: np.ndarray,
               sighting_covariances: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(K, N) the squared Mahalanobis distances (``gate_costs``) and (K, N) the determinants of the pairs' spreads."""
    nu = sighting_polar[None, :, :] - track_polar[:, None, :]
    nu[..., 1] = np.remainder(nu[..., 1] + np.pi, 2 * np.pi) - np.pi
    spread = track_covariances[:, None] + sighting_covariances[None, :]
    a, b, c, d = spread[..., 0, 0], spread[..., 0, 1], spread[..., 1, 0], spread[..., 1, 1]
    n0, n1 = nu[..., 0], nu[..., 1]
    determinant = a * d - b * c
    return (d * n0 ** 2 - (b + c) * n0 * n1 + a * n1 ** 2) / determinant, determinant


def assign(costs: np.ndarray, gate: float, gated: np.ndarray | None = None) -> list[tuple[int, int]]:
    """The (row, column) pairs of least total cost, each row and column at most once, none beyond ``gate``.

    Pairs beyond the gate (or not finite) cost ``FORBIDDEN``, so the assignment first matches as many
    pairs inside the gate as it can, at the least cost among those; forbidden pairs it had to take are dropped.
    ``gated``: the distances the gate is on, where they are not ``costs`` themselves.
    """
    if costs.size == 0:
        return []
    gated = costs if gated is None else gated
    inside = np.isfinite(costs) & np.isfinite(gated) & (gated <= gate)
    rows, columns = linear_sum_assignment(np.where(inside, costs, FORBIDDEN))
    return [(int(r), int(c)) for r, c in zip(rows, columns, strict=True) if inside[r, c]]


def assign_in_two_stages(costs: np.ndarray, confident: Sequence[int], weak: Sequence[int], gate: float,
                         gated: np.ndarray | None = None, tentative: Sequence[int] = ()) -> list[tuple[int, int]]:
    """(row, column) pairs of ``costs`` (K tracks by N sightings) as ByteTrack assigns them: the ``confident``
    columns against every row first, then the ``weak`` columns against the rows left unmatched. Rows named
    ``tentative`` (tracks not yet confirmed) take part only after that, in a third stage, against the confident
    columns left: a young track does not take a sighting a confirmed one could. ``gated``: see ``assign``."""
    gated = costs if gated is None else gated
    late = set(tentative)
    rows = [row for row in range(costs.shape[0]) if row not in late]
    pairs = _stage(costs, gated, rows, list(confident), gate)
    left = [row for row in rows if row not in {r for r, _ in pairs}]
    pairs += _stage(costs, gated, left, list(weak), gate)
    unused = [n for n in confident if n not in {c for _, c in pairs}]
    return pairs + _stage(costs, gated, sorted(late), unused, gate)


def _stage(costs: np.ndarray, gated: np.ndarray, rows: list[int], columns: list[int],
           gate: float) -> list[tuple[int, int]]:
    if not rows or not columns:
        return []
    picked = np.ix_(rows, columns)
    return [(rows[r], columns[k]) for r, k in assign(costs[picked], gate, gated[picked])]


def box_overlap(first: Box, second: Box) -> float:
    """Intersection over union of two (x, y, width, height) boxes, 0 when they do not meet."""
    x0, y0 = max(first[0], second[0]), max(first[1], second[1])
    x1 = min(first[0] + first[2], second[0] + second[2])
    y1 = min(first[1] + first[3], second[1] + second[3])
    meet = max(x1 - x0, 0.0) * max(y1 - y0, 0.0)
    union = first[2] * first[3] + second[2] * second[3] - meet
    return meet / union if union > 0 else 0.0
