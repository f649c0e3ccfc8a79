"""The distractors' own paths: across the line of sight between follower and target, and close by the target.

Each distractor drives to waypoints it picks itself, alternately a point beside the line of
sight (on the far side from where it is, so its path crosses the line) and a point close to
the target, at its own speed; it replans when it arrives or after ``REPLAN_SECONDS``. It
yields like a person with manners: within ``YIELD_DISTANCE`` of the follower or the target it
turns and moves away from them, so a lost target is the follower's doing, never a push or a
blocked path. Walls,
obstacles and other robots it steers around (``steering.steer``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from deeptrack_cli.envs.steering import Room, steer
from deeptrack_cli.sim.scene import Scene

REPLAN_SECONDS = 8.0
ARRIVED = 0.35  # m
YIELD_DISTANCE = 0.75  # m, base centre to the follower's or the target's
TURN_GAIN = 1.5  # 1/s, turn rate per radian of heading error
SPEED = (0.2, 0.45)  # m/s, a distractor's cruising speed


class DistractorPilot:
    def __init__(self, rng: np.random.Generator, room: Room):
        self.rng, self.room = rng, room
        self.speed = float(rng.uniform(*SPEED))
        self.waypoint: np.ndarray | None = None
        self.crossing = bool(rng.random() < 0.5)
        self.since = 0.0
        self.turning = 0.0  # the way it turns on the spot while no arc is clear (0: it is not)

    def command(self, own: np.ndarray, follower: np.ndarray, target: np.ndarray, others: list[np.ndarray],
                period: float) -> tuple[float, float]:
        """(v, w) for the next camera period."""
        self.since += period
        if self.waypoint is None or self.since > REPLAN_SECONDS or np.hypot(*(self.waypoint - own[:2])) < ARRIVED:
            self.waypoint = self._next_waypoint(own, follower, target)
            self.since = 0.0
        near = min((follower, target), key=lambda pose: np.hypot(*(own[:2] - pose[:2])))
        yielding = np.hypot(*(own[:2] - near[:2])) < YIELD_DISTANCE  # make way: back off from whoever is near
        goal = own[:2] + (own[:2] - near[:2]) if yielding else self.waypoint
        bearing = math.atan2(goal[1] - own[1], goal[0] - own[0]) - own[2]
        error = math.atan2(math.sin(bearing), math.cos(bearing))
        v = self.speed * max(math.cos(error), 0.0)
        w = float(np.clip(TURN_GAIN * error, -1.0, 1.0))
        return self._keep_turning(v, steer(own, v, w, self.room, [follower[:2], target[:2], *others]))

    def _keep_turning(self, v: float, steered: tuple[float, float]) -> tuple[float, float]:
        """Boxed in (the steering rule stops it and turns it on the spot), it keeps turning the way it
        began until an arc is clear: its goal and the rule's open side may disagree, and turning back
        and forth between them would leave it standing in the follower's way."""
        if v > 0 and steered[0] == 0:
            self.turning = self.turning or steered[1]
            return 0.0, self.turning
        self.turning = 0.0
        return steered

    def _next_waypoint(self, own: np.ndarray, follower: np.ndarray, target: np.ndarray) -> np.ndarray:
        self.crossing = not self.crossing
        for _ in range(50):
            point = self._crossing_point(own, follower, target) if self.crossing else self._near_target(target)
            if self.room.clearance(*point) > 0.6:
                return point
        return np.clip(target[:2], -self.room.half + 1.0, self.room.half - 1.0)

    def _crossing_point(self, own: np.ndarray, follower: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Beside the line of sight, on the side away from the distractor, so its path crosses the line."""
        line = target[:2] - follower[:2]
        along = follower[:2] + self.rng.uniform(0.3, 0.9) * line
        normal = np.array([-line[1], line[0]]) / max(np.hypot(*line), 1e-6)
        side = -math.copysign(1.0, float(np.dot(own[:2] - along, normal)))
        return along + side * self.rng.uniform(0.8, 1.6) * normal

    def _near_target(self, target: np.ndarray) -> np.ndarray:
        angle = self.rng.uniform(-math.pi, math.pi)
        return target[:2] + self.rng.uniform(0.9, 1.4) * np.array([math.cos(angle), math.sin(angle)])


def pilot_answers(scene: Scene, pilots: Sequence[DistractorPilot], period: float
                  ) -> tuple[list[np.ndarray], list[tuple[float, float]]]:
    """Where each distractor of ``scene`` stands and what its pilot answers for the next ``period``, every pilot
    seeing the others where they stand now: the one way distractors are driven, in both modes."""
    follower, target = scene.follower.pose(), scene.target.pose()
    poses = [robot.pose() for robot in scene.distractors]
    answers = []
    for k, pilot in enumerate(pilots):
        others = [pose[:2] for j, pose in enumerate(poses) if j != k]
        answers.append(pilot.command(poses[k], follower, target, others, period))
    return poses, answers
