"""Rays along the floor against discs and turned boxes: where each of a fan of rays first meets a shape.

Plain NumPy, no simulator, so the follower's free-range scan (``envs/free_range.py``) and the
obstacle kinds (``sim/obstacle_kinds/``) share one answer. Every function takes an ``origin``
(x, y) and ``direction`` (N, 2) unit vectors and returns (N,) distances, m: 0 from inside the
shape, ``inf`` for a ray that misses it.
"""

from __future__ import annotations

import math

import numpy as np


def to_disc(origin: np.ndarray, direction: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    offset = origin - centre
    b = direction @ offset
    c = float(offset @ offset) - radius**2
    if c <= 0:
        return np.zeros(len(direction))  # inside it
    disc = b**2 - c
    t = -b - np.sqrt(np.clip(disc, 0.0, None))
    return np.where((disc >= 0) & (t >= 0), t, np.inf)


def to_box(origin: np.ndarray, direction: np.ndarray, centre: np.ndarray, yaw: float,
           half: tuple[float, float]) -> np.ndarray:
    """A box of half extents ``half`` turned by ``yaw`` about ``centre``: the slab test in the box's own frame."""
    cos, sin = math.cos(yaw), math.sin(yaw)
    rotate = np.array([[cos, sin], [-sin, cos]])  # room -> box frame
    start = rotate @ (origin - centre)
    heading = direction @ rotate.T
    extents = np.asarray(half)
    with np.errstate(divide="ignore", invalid="ignore"):
        low, high = (-extents - start) / heading, (extents - start) / heading
    near = np.where(np.isnan(low), -np.inf, np.minimum(low, high)).max(axis=1)
    far = np.where(np.isnan(high), np.inf, np.maximum(low, high)).min(axis=1)
    parallel_outside = ((heading == 0) & (np.abs(start) > extents)).any(axis=1)
    if (np.abs(start) <= extents).all():
        return np.zeros(len(direction))
    return np.where((near <= far) & (far >= 0) & ~parallel_outside, np.clip(near, 0.0, None), np.inf)
