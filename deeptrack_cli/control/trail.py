"""The target's trail: where to steer when an obstacle stands between the follower and the target.

The target steers round walls and obstacles with a wider margin than the follower needs, so the
places it drove through are a way the follower can take. While the straight way from the follower
to the target keeps the follower's clearance, the law steers at the target itself; once it does
not, the follower steers at the newest place of the trail it can reach in a straight line (the
"carrot"), at the distance along that way (or, once the target is nearer than the standoff in a
straight line, at that straight distance: the distance band is measured straight, and a trail that
doubles back must not draw the follower onto the target), and keeps doing so until the straight way to the
target is clear again by a wider margin (so the choice does not flip from tick to tick at the
edge of an obstacle). The carrot only moves forward along the trail, never back to older places.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from deeptrack_cli.control.law import TargetEstimate
from deeptrack_cli.envs.steering import Room
from deeptrack_cli.sim.pose import wrap_angle

TRAIL_TICKS = 300  # places kept (30 s at 10 Hz)
CLEARANCE = 0.3  # m, a straight way keeps this far from walls and obstacles (the follower's margin)
RELEASE_CLEARANCE = 0.4  # m, the straight way to the target is clear again only at this margin
REACH = 4.0  # m along the trail, the farthest back a carrot is looked for
SEGMENT_STEP = 0.05  # m between the points a straight way is checked at


def straight_way_is_clear(start: np.ndarray, end: np.ndarray, room: Room, clearance: float = CLEARANCE) -> bool:
    """Whether the straight way from ``start`` to ``end`` keeps ``clearance`` from walls and obstacles,
    or, where ``start`` is already closer to one, comes no closer (as ``steering.arc_is_clear``)."""
    length = float(np.hypot(*(end - start)))
    steps = max(2, int(math.ceil(length / SEGMENT_STEP)) + 1)
    points = start[None, :] + np.linspace(0.0, 1.0, steps)[:, None] * (end - start)[None, :]
    free = room.clearances(points)
    return bool((free >= min(clearance, float(free[0]))).all())


class Trail:
    """The target's last places and the carrot the follower steers at while the way is blocked."""

    def __init__(self) -> None:
        self.places: deque[tuple[int, np.ndarray]] = deque(maxlen=TRAIL_TICKS)  # (tick, [x, y]), oldest first
        self.ticks = 0
        self.carrot: int | None = None  # tick of the place steered at, None while the way is clear

    def add(self, place: np.ndarray) -> None:
        self.places.append((self.ticks, np.asarray(place[:2], dtype=np.float64).copy()))
        self.ticks += 1

    def estimate(self, follower: np.ndarray, target: np.ndarray, room: Room, speed: float,
                 standoff: float = 0.0) -> TargetEstimate | None:
        """The carrot as the law's target (its bearing, the distance along the way to the target or the
        straight one when that is under ``standoff``, the trail's heading there), or None: the law steers
        at the target itself."""
        here = follower[:2]
        margin = RELEASE_CLEARANCE if self.carrot is not None else CLEARANCE
        if straight_way_is_clear(here, target[:2], room, margin):
            self.carrot = None
            return None
        places = list(self.places)
        along = 0.0  # m, from the place looked at to the target, along the trail
        for k in range(len(places) - 2, -1, -1):  # newest first
            (_, newer), (tick, place) = places[k + 1], places[k]
            along += float(np.hypot(*(newer - place)))
            if along > REACH or (self.carrot is not None and tick < self.carrot):
                break
            if straight_way_is_clear(here, place, room):
                self.carrot = tick
                return _estimate(follower, place, newer - place, target, along, speed, standoff)
        self.carrot = None
        return None


def _estimate(follower: np.ndarray, place: np.ndarray, way: np.ndarray, target: np.ndarray, along: float,
              speed: float, standoff: float) -> TargetEstimate:
    offset = place - follower[:2]
    heading = math.atan2(way[1], way[0]) if float(np.hypot(*way)) > 1e-6 else float(target[2])
    straight = float(np.hypot(*(target[:2] - follower[:2])))
    distance = straight if straight < standoff else float(np.hypot(*offset)) + along
    return TargetEstimate(distance, wrap_angle(math.atan2(offset[1], offset[0]) - follower[2]),
                          wrap_angle(heading - follower[2]), speed)
