"""What the planner is given each tick: the follower, the map it keeps clear of, and where the robots will be.

Everything is in one map frame: the room's for the expert (the simulator's truth), the
follower's odometry frame for a follower that builds its own map. The robots' futures are
predicted paths at the planner's step times (``Planner.times``), from their tracks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


class ClearanceMap(Protocol):
    """What the planner asks of a map: free distance at points, and whether a line of sight is open."""

    def clearances(self, points: np.ndarray) -> np.ndarray:
        """(...,) free distance, m, from each point (..., 2) to the nearest wall or obstacle edge."""

    def sight_is_clear(self, eyes: np.ndarray, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(...,) whether nothing stands between each eye and its point, both (..., 2)."""

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The lowest and highest corner (x, y each) of the floor the map covers."""

    def within(self, low: np.ndarray, high: np.ndarray, reach: float) -> ClearanceMap:
        """The same map cut to what points in the box [low, high] can come within ``reach`` of (a speed-up:
        it must answer as the whole map for such points). ``obstacles`` empty: nothing blocks a sight line."""


@dataclass(frozen=True)
class Drive:
    """The follower's wheels: what it may be sent and how fast it gets there."""

    v_min: float  # m/s (negative: it may back off)
    v_max: float  # m/s
    w_max: float  # rad/s, either way
    wheel_accel: float  # m/s^2, per wheel rim
    half_track: float  # m, half the wheel separation


@dataclass(frozen=True)
class PlanScene:
    """One tick's question to the planner."""

    pose: np.ndarray  # [x, y, yaw] of the follower in the map frame
    velocity: np.ndarray  # (v, w) it drives now (its wheels ramp on from there)
    standoff: float  # m, the distance to keep
    distance_band: float  # share of the standoff the distance may stray before the target is lost
    half_fov: float  # rad, half the camera's field of view
    target: np.ndarray | None  # (T, 2) where the target will be, map frame; None: no target to follow
    others: np.ndarray  # (K, T, 2) where the other robots will be
    map: ClearanceMap | None = None  # None: open floor
    law: np.ndarray | None = None  # (2,) the follower law's command, tried beside the lattice
    out_of_view_seconds: float = 0.0  # s the target has been outside the field of view until now
    lost_seconds: float = 2.0  # s out of view after which the target counts as lost
    near_costs: bool = True  # whether coming nearer the target than the standoff costs (False: its place is a
    # guess, as a coasting track's is, and backing off a guess loses the robot that drove on)

    def __post_init__(self) -> None:
        if self.standoff <= 0 or not np.isfinite(self.standoff):
            raise ValueError(f"plan standoff {self.standoff} must be a positive number of metres")
