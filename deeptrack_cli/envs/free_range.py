"""How far the floor in front of the follower is free, bearing by bearing: what its camera shows of the way.

The field of view is cut into ``FREE_BINS`` equal bins, ordered as the image's columns go
(left to right, so from +half the field of view to -half); a bin's free range is the distance
from the follower's base centre to the nearest wall, obstacle or other robot along any of
``RAYS_PER_BIN`` rays spread over the bin, capped at ``MAX_RANGE``. An obstacle counts with
what a robot driving the floor can hit of it (its kind's ``floor_hit``), robots as discs. This
is the truth the follower's free-range head learns to read from the camera
(``train/follower_tasks.py``) and the scan a privileged probe drives on; a horizontal mirror of
the frame reverses the bins.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from deeptrack_cli.configs.network import FREE_RANGE_BINS as FREE_BINS
from deeptrack_cli.configs.network import FREE_RANGE_SCALE as MAX_RANGE
from deeptrack_cli.configs.sim import RobotConfig
from deeptrack_cli.sim.rays import to_disc

if TYPE_CHECKING:  # the follower reads scans without the simulator
    from deeptrack_cli.sim.obstacle_kinds.base import Obstacle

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
        hit = np.minimum(hit, obstacle.floor_hit(origin, direction))
    for robot in robots:
        hit = np.minimum(hit, to_disc(origin, direction, np.asarray(robot[:2], dtype=np.float64), ROBOT_RADIUS))
    return hit.reshape(bins, RAYS_PER_BIN).min(axis=1)


def _to_walls(origin: np.ndarray, direction: np.ndarray, half: float) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = np.where(direction > 0, (half - origin) / direction,
                         np.where(direction < 0, (-half - origin) / direction, np.inf))
    return np.clip(reach.min(axis=1), 0.0, None)
