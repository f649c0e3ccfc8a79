"""The follower's way round what its camera shows: a short memory of free-range scans and the expert's look-ahead on it.

Each frame gives a free-range scan (``envs/free_range.py``: how far the floor is free in each
bin of the field of view; the network's free-range head reads it from the frame). The scan's
hits are kept as points in the follower's own frame, moved by its own motion (the odometry it
already passes to ``Follower.act``) for ``KEEP_SECONDS``, so a corner that has left the view
while the follower turns is still there. A kept point that comes back into view is dropped
when the new scan sees past it, and kept while something nearer hides it.

The command is the privileged expert's rule (``control/lookahead.py``) on these points and on
the follower's own estimate of the target: the law's command while its arc keeps clear, else
the clear turn nearest it, and when that would keep the target out of view too long the clear
command that brings it back soonest. No map, no localisation: points of the last seconds only.
"""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.configs.sim import RobotConfig
from deeptrack_cli.control.law import TargetEstimate
from deeptrack_cli.control.lookahead import Drive, Scene2D, plan
from deeptrack_cli.control.target_filter import drive_arc
from deeptrack_cli.envs.free_range import MAX_RANGE, ray_bearings

KEEP_SECONDS = 3.0  # how long a point out of view is remembered
FREE_MARGIN = 0.1  # m: a bin read this close to the cap is free; a kept point this much past a new hit is hidden
ROBOT = RobotConfig()  # the TurtleBot-2's base: the follower's acceleration and track


class SeenPoints:
    """What must be kept clear of: the points of the room's ``clearance`` interface (``steering.Room``)."""

    def __init__(self, points: np.ndarray):
        self.points = points  # (M, 2), the follower's frame

    def clearance(self, x: float, y: float) -> float:
        if not len(self.points):
            return math.inf
        return float(np.hypot(self.points[:, 0] - x, self.points[:, 1] - y).min())

    def clearances(self, points: np.ndarray) -> np.ndarray:
        if not len(self.points):
            return np.full(points.shape[:-1], math.inf)
        gaps = points[..., None, :] - self.points
        return np.sqrt((gaps**2).sum(axis=-1)).min(axis=-1)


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
