"""The follower's way round what its camera shows: a short memory of free-range scans and the expert's look-ahead on it.

Each frame gives a free-range scan (``envs/free_range.py``: how far the floor is free in each
bin of the field of view; the network's free-range head reads it from the frame). The scan's
hits are kept as points in the follower's own frame, moved by its own motion (the odometry it
already passes to ``Follower.act``) for ``KEEP_SECONDS``, so a corner that has left the view
while the follower turns is still there. A kept point that comes back into view is dropped
when the new scan sees past it, and kept while something nearer hides it.

The command is the privileged expert's rule (``envs/lookahead.py``) on these points and on
the follower's own estimate of the target: the law's command while its arc keeps clear, else
the clear turn nearest it, and when that would keep the target out of view too long the clear
command that brings it back soonest. No map, no localisation: points of the last seconds only.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from deeptrack_cli.configs.sim import RobotConfig
from deeptrack_cli.control.law import TargetEstimate
from deeptrack_cli.control.target_filter import drive_arc
from deeptrack_cli.envs.free_range import MAX_RANGE, ray_bearings
from deeptrack_cli.envs.lookahead import Drive, Scene2D, plan

KEEP_SECONDS = 3.0  # how long a point out of view is remembered
FREE_MARGIN = 0.1  # m: a bin read this close to the cap is free; a kept point this much past a new hit is hidden
ROBOT = RobotConfig()  # the TurtleBot-2's base: the follower's acceleration and track
FIELD_CELL = 0.02  # m, the clearance grid's cells
FIELD_REACH = 3.0  # m: the clearance grid spans this far from the follower either way
FIELD_SIZE = int(round(2 * FIELD_REACH / FIELD_CELL))
MASK_ERROR = 0.02  # the 5x5 mask's distance transform is within this share of the exact distance


class SeenPoints:
    """What must be kept clear of: the points of the room's ``clearance`` interface (``steering.Room``).

    The look-ahead asks for the clearance of thousands of arc points a frame, so the kept points
    within FIELD_REACH of the follower are drawn into a grid of FIELD_CELL cells and its distance
    transform is read instead; a cell's figure is lowered by its diagonal and by the transform's
    error, so it never claims more room than there is. Points beyond the grid, and questions about
    places beyond it, take the exact distance.
    """

    def __init__(self, points: np.ndarray):
        self.points = points  # (M, 2), the follower's frame
        inside = _grid_cells(points)[1]
        self.outside = points[~inside]
        self.field = _distance_field(points[inside]) if inside.any() else None

    def clearance(self, x: float, y: float) -> float:
        column, row = math.floor((x + FIELD_REACH) / FIELD_CELL), math.floor((y + FIELD_REACH) / FIELD_CELL)
        if self.field is not None and not len(self.outside) and 0 <= column < FIELD_SIZE and 0 <= row < FIELD_SIZE:
            return float(self.field[row, column])  # the steering rule asks point by point: the fast way
        return float(self.clearances(np.array([[x, y]]))[0])

    def clearances(self, places: np.ndarray) -> np.ndarray:
        result = np.full(places.shape[:-1], math.inf)
        if self.field is not None:
            cells, inside = _grid_cells(places)
            read = self.field[np.clip(cells[..., 1], 0, FIELD_SIZE - 1), np.clip(cells[..., 0], 0, FIELD_SIZE - 1)]
            if not inside.all():  # places beyond the grid: the exact distance, for them only
                read[~inside] = _nearest(places[~inside], self.points)
            result = read
        if len(self.outside):
            result = np.minimum(result, _nearest(places, self.outside))
        return result


def _grid_cells(places: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The clearance grid's cell [column, row] of each place, and whether it lies inside the grid."""
    cells = np.floor((places + FIELD_REACH) / FIELD_CELL).astype(np.int64)
    return cells, ((cells >= 0) & (cells < FIELD_SIZE)).all(axis=-1)


def _nearest(places: np.ndarray, points: np.ndarray) -> np.ndarray:
    gaps = places[..., None, :] - points
    return np.sqrt((gaps**2).sum(axis=-1)).min(axis=-1)


def _distance_field(points: np.ndarray) -> np.ndarray:
    """(N, N) m from each cell's centre to the nearest cell holding a point, lowered by the mask's error and a
    cell's diagonal (rows: y, columns: x); ``points`` all lie inside the grid."""
    free = np.full((FIELD_SIZE, FIELD_SIZE), 255, dtype=np.uint8)
    cells = _grid_cells(points)[0]
    free[cells[:, 1], cells[:, 0]] = 0
    field = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_5).astype(np.float64)  # 2x the exact one's speed
    return field * FIELD_CELL * (1 - MASK_ERROR) - FIELD_CELL * math.sqrt(2)


class Surroundings:
    """The kept hits of the free-range scans, in the follower's frame."""

    def __init__(self, hfov_deg: float, bins: int):
        self.half_fov = math.radians(hfov_deg) / 2
        self.rays = ray_bearings(hfov_deg, bins)  # (bins, rays)
        self.bins = bins
        self.reset()

    def reset(self) -> None:
        self.points = np.zeros((0, 2))
        self.times = np.zeros(0)

    def move(self, own_velocity: np.ndarray, dt: float) -> None:
        """Carry the points back by what the follower drove over ``dt`` (an arc of its own [v, w])."""
        dx, dy, turn = drive_arc(np.zeros(3), float(own_velocity[0]), float(own_velocity[1]), dt)
        cos, sin = math.cos(turn), math.sin(turn)
        shifted = self.points - np.array([dx, dy])
        self.points = shifted @ np.array([[cos, -sin], [sin, cos]])  # rotate by -turn

    def see(self, ranges: np.ndarray, t: float) -> None:
        """Take a new scan (``bins`` free ranges, m, left to right) at time ``t``."""
        ranges = np.clip(np.asarray(ranges, dtype=np.float64), 0.0, MAX_RANGE)
        keep = self.times > t - KEEP_SECONDS
        if len(self.points):
            bearing = np.arctan2(self.points[:, 1], self.points[:, 0])
            distance = np.hypot(self.points[:, 0], self.points[:, 1])
            inside = np.abs(bearing) < self.half_fov
            column = np.clip(((self.half_fov - bearing) / (2 * self.half_fov) * self.bins).astype(int), 0,
                             self.bins - 1)
            hidden = distance > ranges[column] + FREE_MARGIN
            keep &= ~inside | hidden
        hits = ranges < MAX_RANGE - FREE_MARGIN
        angles = self.rays[hits]
        reach = np.repeat(ranges[hits], self.rays.shape[1])
        new = np.stack([reach * np.cos(angles.ravel()), reach * np.sin(angles.ravel())], axis=1)
        self.points = np.concatenate([self.points[keep], new])
        self.times = np.concatenate([self.times[keep], np.full(len(new), t)])

    def command(self, law: tuple[float, float], own_velocity: np.ndarray, target: TargetEstimate, turn_rate: float,
                out_of_view: float, w_max: float) -> tuple[float, float]:
        """The look-ahead's answer to the law's command, on the kept points and the estimated target."""
        angle = target.bearing
        target_pose = np.array([target.distance * math.cos(angle), target.distance * math.sin(angle),
                                target.heading])
        drive = Drive(np.zeros(3), np.asarray(own_velocity, dtype=np.float64), w_max, ROBOT.max_wheel_accel,
                      ROBOT.wheel_separation / 2)
        scene = Scene2D(SeenPoints(self.points), [], target_pose, (max(target.speed, 0.0), turn_rate),
                        self.half_fov, out_of_view)
        v, w = plan(np.asarray(law, dtype=np.float64), drive, scene)
        return float(v), float(w)
