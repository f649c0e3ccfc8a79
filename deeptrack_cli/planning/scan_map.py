"""The follower's own map: the hits of its free-floor scans, kept in its odometry frame, as the planner's map.

A follower has no room plan. Each frame its perception gives a free-floor scan (how far the floor
is free bin by bin across the field of view, perception/record.py's ``FreeFloor``); where a bin
ends short of the scan's reach something stands there, and that hit is kept as a point in the
odometry frame (the follower's own motion integrated: no localisation). A kept point that comes
back into view is dropped when the new scan sees past it, and one out of view is forgotten after
``keep_seconds``; so is one nearer than ``blind`` (the frame's lowest row meets the floor about
0.6 m ahead of a TurtleBot's base, and a reading just past it is poor), where no scan can see past
it. A scan ends on the robots in view too, the target among them: those hits are not kept
(``robots``), since a robot moves and the planner keeps clear of it by its track; kept as a wall,
the target would stand between the follower and itself, hiding itself from every rollout.
``snapshot`` gives the planner one tick's map: the points drawn into a grid around the follower
whose distance transform answers ``clearances`` and whose sampled segments answer
``sight_is_clear``; the floor beyond what was seen counts as free.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from deeptrack_cli.domain.frames import rotation, to_frame

KEEP_SECONDS = 12.0  # s a point out of view is remembered
FREE_MARGIN = 0.1  # m: a bin read this close to its reach is open; a kept point this far past a new hit is seen through
CELL = 0.05  # m, the distance grid's cells
REACH = 4.0  # m: the grid spans this far from the follower either way
SIGHT_SAMPLES = 12  # points a line of sight is checked at
HIT_RADIUS = 0.1  # m: a line of sight passing nearer a kept hit than this is blocked (hits lie a scan bin apart)
ROBOT_MASK = 0.45  # m from a robot's reported centre within which a hit is the robot's (its radius, 0.18 m, and
# the spread of a detector's distance reading)
ROBOT_RADIUS = 0.18  # m, a TurtleBot's: how wide a robot seen now stands across the scan's bins
ROBOT_FRONT = 1.0  # m: along a robot seen now, a hit up to this much nearer than its reported centre is its front (the
# detector reads the floor ending 0.2-0.3 m short of the target at 1.6-2.4 m, up to 1.0 m short at 2.4-2.8 m)


class ScanMap:
    """The kept scan hits (module text); ``see`` each frame, ``snapshot`` for the planner."""

    def __init__(self, reach: float, keep_seconds: float = KEEP_SECONDS, blind: float = 0.0):
        if not reach > FREE_MARGIN or not keep_seconds > 0 or not 0 <= blind < reach:
            raise ValueError(f"scan map reach {reach} m must exceed {FREE_MARGIN} m, keep_seconds "
                             f"{keep_seconds} must be positive and blind {blind} m within [0, reach)")
        self.scan_reach, self.keep_seconds, self.blind = reach, keep_seconds, blind
        self.reset()

    def reset(self) -> None:
        self.points = np.zeros((0, 2))  # odometry frame
        self.times = np.zeros(0)

    def see(self, pose: np.ndarray, bearings: np.ndarray, ranges: np.ndarray, time: float,
            robots: np.ndarray | None = None, seen: np.ndarray | None = None) -> None:
        """Take the scan ``ranges`` (m) along ``bearings`` (rad, left to right) seen from ``pose`` [x, y, yaw];
        a hit within ``ROBOT_MASK`` of one of ``robots`` ((K, 2) forward, left m: the robots seen or tracked now)
        is not kept. ``seen`` ((S, 2) forward, left m) are the robots surely in view now: the floor is open up to
        each, so in the bins it covers a hit up to ``ROBOT_FRONT`` nearer than its centre is its front, not kept,
        a kept hit nearer than it is seen through, and a kept hit within ``ROBOT_MASK`` of it is dropped (a robot
        stands there)."""
        pose = np.asarray(pose, dtype=np.float64)
        ranges = np.clip(np.asarray(ranges, dtype=np.float64), 0.0, self.scan_reach)
        bearings = np.asarray(bearings, dtype=np.float64)
        half_bin = abs(bearings[0] - bearings[1]) / 2 if len(bearings) > 1 else math.pi
        keep = self.times > time - self.keep_seconds
        fronts = np.zeros(len(ranges), dtype=bool)  # the bins whose hit is a seen robot's front
        open_to = ranges  # how far each bin's floor is open, for seeing through kept hits
        if seen is not None and len(seen):
            seen = np.asarray(seen, dtype=np.float64).reshape(-1, 2)
            reach = np.hypot(seen[:, 0], seen[:, 1])
            covers = np.abs(bearings[None] - np.arctan2(seen[:, 1], seen[:, 0])[:, None]) \
                < np.arctan2(ROBOT_RADIUS, np.maximum(reach, ROBOT_RADIUS))[:, None] + half_bin  # (S, bins)
            fronts = (covers & (ranges[None] > reach[:, None] - ROBOT_FRONT)
                      & (ranges[None] < reach[:, None] + ROBOT_MASK)).any(axis=0)
            open_to = np.maximum(ranges, np.where(covers, reach[:, None] - ROBOT_MASK, 0.0).max(axis=0))
        local = to_frame(pose, self.points)  # the kept hits in the follower's frame
        if seen is not None and len(seen) and len(local):
            keep &= np.hypot(*(local[:, None] - seen[None]).transpose(2, 0, 1)).min(axis=1) > ROBOT_MASK
        if len(self.points) and len(bearings) > 1:
            bearing, distance = np.arctan2(local[:, 1], local[:, 0]), np.hypot(local[:, 0], local[:, 1])
            inside = (bearing <= bearings.max() + half_bin) & (bearing >= bearings.min() - half_bin) & (
                distance >= self.blind)  # nearer than the floor the camera sees: out of view
            nearest = np.abs(bearing[:, None] - bearings[None, :]).argmin(axis=1)
            keep &= ~inside | (distance > open_to[nearest] + FREE_MARGIN)  # hidden behind a nearer hit
        hits = (ranges < self.scan_reach - FREE_MARGIN) & ~fronts
        local = np.stack([ranges[hits] * np.cos(bearings[hits]), ranges[hits] * np.sin(bearings[hits])], axis=1)
        if robots is not None and len(robots) and len(local):
            near = np.hypot(*(local[:, None, :] - np.asarray(robots, dtype=np.float64)[None]).transpose(2, 0, 1))
            local = local[near.min(axis=1) > ROBOT_MASK]
        new = pose[:2] + local @ rotation(pose[2]).T
        self.points = np.concatenate([self.points[keep], new])
        self.times = np.concatenate([self.times[keep], np.full(len(new), float(time))])

    def snapshot(self, centre: np.ndarray) -> PointMap:
        return PointMap(self.points, np.asarray(centre, dtype=np.float64)[:2])


class PointMap:
    """One tick's map for the planner (planning/scene.py's ``ClearanceMap``), around ``centre``."""

    def __init__(self, points: np.ndarray, centre: np.ndarray, reach: float = REACH):
        self.points, self.centre, self.reach = points, centre, reach
        self.low = centre - reach
        self.size = int(round(2 * reach / CELL))
        free = np.full((self.size, self.size), 255, np.uint8)
        cells = np.floor((points - self.low) / CELL).astype(np.int64)
        inside = ((cells >= 0) & (cells < self.size)).all(axis=1)
        free[cells[inside, 1], cells[inside, 0]] = 0
        if inside.any():
            self.field = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_5) * CELL - CELL * math.sqrt(2) / 2
        else:
            self.field = np.full((self.size, self.size), reach, np.float32)
        self._clear: dict[float, np.ndarray] = {}  # by the clearance a sight line must keep: each cell's answer

    @property
    def obstacles(self) -> bool:
        """Whether anything may block a line of sight (the planner skips the test on open floor)."""
        return len(self.points) > 0

    def clearances(self, points: np.ndarray) -> np.ndarray:
        """(...,) m from each point to the nearest kept hit; beyond the grid, the grid's reach (open floor)."""
        cells = np.floor((points - self.low) / CELL).astype(np.int64)
        inside = ((cells >= 0) & (cells < self.size)).all(axis=-1)
        read = self.field[np.clip(cells[..., 1], 0, self.size - 1), np.clip(cells[..., 0], 0, self.size - 1)]
        return np.where(inside, read, self.reach).astype(np.float64)

    def sight_is_clear(self, eyes: np.ndarray, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether no kept hit comes within ``margin`` of the segment from each eye to its point (sampled): each
        sample's ``clearances`` above ``margin + HIT_RADIUS``, read from a grid of that answer per cell (its border
        the answer beyond the grid). The samples are placed in float32 cells: a planner asks thousands a tick."""
        share = (np.arange(1, SIGHT_SAMPLES, dtype=np.float32) / SIGHT_SAMPLES)[:, None]
        eyes, points = (((np.asarray(q, dtype=np.float64) - self.low) / CELL).astype(np.float32)
                        for q in (eyes, points))
        eyes, points = np.broadcast_arrays(eyes, points)
        cells = np.floor(eyes[..., None, :] + share * (points - eyes)[..., None, :]).astype(np.int64) + 1
        np.clip(cells, 0, self.size + 1, out=cells)
        return self._clear_grid(margin + HIT_RADIUS)[cells[..., 1], cells[..., 0]].all(axis=-1)

    def _clear_grid(self, above: float) -> np.ndarray:
        """(size + 2, size + 2) whether each cell's clearance is above ``above`` m, bordered by the answer beyond."""
        if above not in self._clear:
            grid = np.full((self.size + 2, self.size + 2), self.reach > above)
            grid[1:-1, 1:-1] = self.field.astype(np.float64) > above
            self._clear[above] = grid
        return self._clear[above]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.low.copy(), self.low + self.size * CELL

    def within(self, low: np.ndarray, high: np.ndarray, reach: float) -> PointMap:
        return self
