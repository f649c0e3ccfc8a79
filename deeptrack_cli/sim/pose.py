"""Planar poses [x, y, yaw] (REP-103: x forward, y left, yaw counter-clockwise)."""

from __future__ import annotations

import math

import numpy as np


def wrap_angle(angle: float) -> float:
    """The same angle in (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


def compose(base: np.ndarray, offset_forward: float, offset_left: float) -> np.ndarray:
    """The world pose at (forward, left) in the frame of ``base``, with ``base``'s heading."""
    x, y, yaw = (float(v) for v in base)
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([x + c * offset_forward - s * offset_left, y + s * offset_forward + c * offset_left, yaw])


def relative(base: np.ndarray, other: np.ndarray) -> np.ndarray:
    """``other`` seen from ``base``: [forward, left, yaw difference]."""
    dx, dy = float(other[0] - base[0]), float(other[1] - base[1])
    c, s = math.cos(base[2]), math.sin(base[2])
    return np.array([c * dx + s * dy, -s * dx + c * dy, wrap_angle(float(other[2] - base[2]))])


def arc_endpoint(v: float, w: float, seconds: float) -> np.ndarray:
    """Where a unicycle driving (v, w) for ``seconds`` ends, in its start frame."""
    theta = w * seconds
    if abs(w) < 1e-9:
        return np.array([v * seconds, 0.0, 0.0])
    radius = v / w
    return np.array([radius * math.sin(theta), radius * (1 - math.cos(theta)), theta])


def arc_velocity(start: np.ndarray, end: np.ndarray, seconds: float) -> np.ndarray:
    """[v, w] of the unicycle arc from ``start`` [x, y, heading] to the point ``end`` [x, y] in ``seconds``.

    ``arc_endpoint``'s inverse: an arc turning phi leaves along a chord at phi / 2 from the
    start heading, so phi = 2 atan2(left, forward) of the chord in the start frame, and the arc
    is the chord times (phi / 2) / sin(phi / 2) long. A chord pointing backwards reads as an arc
    of more than half a turn.
    """
    dx, dy = float(end[0] - start[0]), float(end[1] - start[1])
    c, s = math.cos(start[2]), math.sin(start[2])
    forward, left = c * dx + s * dy, -s * dx + c * dy
    half = math.atan2(left, forward)
    chord = math.hypot(forward, left)
    length = chord if half == 0.0 else chord * half / math.sin(half)
    return np.array([length / seconds, 2 * half / seconds])
