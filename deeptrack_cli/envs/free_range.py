"""How far the floor in front of the follower is free, bearing by bearing: what its camera shows of the way.

The field of view is cut into ``FREE_BINS`` equal bins, ordered as the image's columns go
(left to right, so from +half the field of view to -half); a bin's free range is the distance
from the follower's base centre to the nearest wall, obstacle or other robot along any of
``RAYS_PER_BIN`` rays spread over the bin, capped at ``MAX_RANGE``. Boxes count with their
own footprint, pillars and robots as discs. This is the truth the follower's free-range head
learns to read from the camera (``train/follower_tasks.py``) and the scan a privileged probe
drives on; a horizontal mirror of the frame reverses the bins.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from deeptrack_cli.configs.network import FREE_RANGE_BINS as FREE_BINS
from deeptrack_cli.configs.network import FREE_RANGE_SCALE as MAX_RANGE
from deeptrack_cli.configs.sim import RobotConfig

if TYPE_CHECKING:  # the follower reads scans without the simulator
    from deeptrack_cli.sim.obstacles import Obstacle

RAYS_PER_BIN = 3
ROBOT_RADIUS = RobotConfig().footprint_radius  # m, a Kobuki base


def bin_bearings(hfov_deg: float, bins: int = FREE_BINS) -> np.ndarray:
    """(bins,) the centre bearing of each bin, rad, left to right (positive first)."""
    half = math.radians(hfov_deg) / 2
    edges = np.linspace(half, -half, bins + 1)
    return (edges[:-1] + edges[1:]) / 2


def ray_bearings(hfov_deg: float, bins: int = FREE_BINS) -> np.ndarray:
    """(bins, RAYS_PER_BIN) bearings of the rays of each bin, rad."""
    half = math.radians(hfov_deg) / 2
    width = 2 * half / bins
    inside = (np.arange(RAYS_PER_BIN) + 0.5) / RAYS_PER_BIN  # spread evenly inside each bin
    return half - width * (np.arange(bins)[:, None] + inside[None, :])


def free_ranges(pose: np.ndarray, half_room: float, obstacles: Sequence[Obstacle], robots: Sequence[np.ndarray],
                hfov_deg: float, bins: int = FREE_BINS) -> np.ndarray:
    """(bins,) free range of each bin, m, from ``pose`` [x, y, yaw] in a square room of half side
    ``half_room`` with ``obstacles`` and other robots at ``robots`` (x, y each)."""
    angles = pose[2] + ray_bearings(hfov_deg, bins).ravel()
    direction = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    origin = np.asarray(pose[:2], dtype=np.float64)
    hit = np.minimum(_to_walls(origin, direction, half_room), MAX_RANGE)
    for obstacle in obstacles:
        if obstacle.shape == "box":
            hit = np.minimum(hit, _to_box(origin, direction, obstacle))
        else:
            hit = np.minimum(hit, _to_disc(origin, direction, np.array([obstacle.x, obstacle.y]), obstacle.half[0]))
    for robot in robots:
        hit = np.minimum(hit, _to_disc(origin, direction, np.asarray(robot[:2], dtype=np.float64), ROBOT_RADIUS))
    return hit.reshape(bins, RAYS_PER_BIN).min(axis=1)


def _to_walls(origin: np.ndarray, direction: np.ndarray, half: float) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = np.where(direction > 0, (half - origin) / direction,
                         np.where(direction < 0, (-half - origin) / direction, np.inf))
    return np.clip(reach.min(axis=1), 0.0, None)


def _to_disc(origin: np.ndarray, direction: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    offset = origin - centre
    b = direction @ offset
    c = float(offset @ offset) - radius**2
    if c <= 0:
        return np.zeros(len(direction))  # inside it
    disc = b**2 - c
    t = -b - np.sqrt(np.clip(disc, 0.0, None))
    return np.where((disc >= 0) & (t >= 0), t, np.inf)


def _to_box(origin: np.ndarray, direction: np.ndarray, box: Obstacle) -> np.ndarray:
    """Slab test in the box's own frame."""
    cos, sin = math.cos(box.yaw), math.sin(box.yaw)
    rotate = np.array([[cos, sin], [-sin, cos]])  # room -> box frame
    start = rotate @ (origin - np.array([box.x, box.y]))
    heading = direction @ rotate.T
    half = np.asarray(box.half)
    with np.errstate(divide="ignore", invalid="ignore"):
        low, high = (-half - start) / heading, (half - start) / heading
    near = np.where(np.isnan(low), -np.inf, np.minimum(low, high)).max(axis=1)
    far = np.where(np.isnan(high), np.inf, np.maximum(low, high)).min(axis=1)
    parallel_outside = ((heading == 0) & (np.abs(start) > half)).any(axis=1)
    if (np.abs(start) <= half).all():
        return np.zeros(len(direction))
    return np.where((near <= far) & (far >= 0) & ~parallel_outside, np.clip(near, 0.0, None), np.inf)
