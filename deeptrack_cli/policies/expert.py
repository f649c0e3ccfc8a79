"""Ground-truth followers at camera rate: the expert and feedback only.

``expert`` drives the follower law of ``control/law.py`` on the simulator's truth: the ceiling
a learned follower aims at, which uses the same law on its own estimates. ``pose-feedback``
keeps only the feedback, v = k_d (d - d*), w = k_b b, and shows what the target's velocity
adds (``copy``, in copy.py, sends the target's velocity alone). In a drawn world both look
ahead (``lookahead.py``): of the commands that keep clear of walls, obstacles and distractors,
the one that keeps the target in view and at its standoff.
"""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.control.detour import Stall, detour
from deeptrack_cli.control.law import TargetEstimate, follow
from deeptrack_cli.control.lookahead import Drive, Scene2D, plan
from deeptrack_cli.control.trail import Trail
from deeptrack_cli.envs.steering import steer_target
from deeptrack_cli.policies.base import CONTINUOUS, Action, Policy, Truth, aim_at, register


def estimate_of(truth: Truth) -> TargetEstimate:
    return TargetEstimate(truth.distance, truth.bearing, truth.heading, float(truth.target_velocity[0]))


def target_pose(follower: np.ndarray, truth: Truth) -> np.ndarray:
    """The target's pose in the room, from the follower's and the relative truth."""
    angle = follower[2] + truth.bearing
    return np.array([follower[0] + truth.distance * math.cos(angle), follower[1] + truth.distance * math.sin(angle),
                     follower[2] + truth.heading])


@register("expert")
class ExpertPolicy(Policy):
    modes = frozenset({CONTINUOUS})
    privileged = True
    feed_forward = True

    def reset(self) -> None:
        self.last_in_view = 0.0  # s, when the target was last inside the field of view
        self.trail = Trail()  # the target's places, and where to steer while the way to it is blocked
        self.stall = Stall(1.0 / self.context.camera_hz)
        self.detouring = False  # planning two commands ahead (control/detour.py) until the target shows again

    def act(self, observation, info) -> Action:
        truth = Truth.of(info)
        aim = aim_at(truth.distance, truth.bearing)  # it follows the target itself, whatever way it steers round to it
        if "room" not in info:
            return Action(self.limited(*follow(estimate_of(truth), self.context.standoff, self.feed_forward)),
                          aim=aim)
        return Action(self._drawn_world(observation, info, truth), aim=aim)

    def _drawn_world(self, observation, info, truth: Truth) -> np.ndarray:
        """The law on the target's steered command (what it will drive), then the look-ahead."""
        follower, room, robots = info["follower_pose"], info["room"], info["distractors_xy"]
        target = target_pose(follower, truth)
        steered = steer_target(target, float(truth.target_velocity[0]), float(truth.target_velocity[1]), room,
                               follower, list(robots), self.context.standoff)
        self.trail.add(target)
        estimate = self.trail.estimate(follower, target, room, steered[0], self.context.standoff) or TargetEstimate(
            truth.distance, truth.bearing, truth.heading, steered[0])
        law = self.limited(*follow(estimate, self.context.standoff, self.feed_forward))
        robot = info["robot"]
        drive = Drive(follower, np.asarray(observation["own_velocity"], dtype=np.float64), self.context.limits.w_max,
                      robot.max_wheel_accel, robot.wheel_separation / 2)
        half_fov = math.radians(self.context.camera.hfov_deg) / 2
        if abs(truth.bearing) < half_fov:
            self.last_in_view = float(info["time_s"])
        scene = Scene2D(room, list(robots), target, steered, half_fov, float(info["time_s"]) - self.last_in_view)
        shown = abs(truth.bearing) < half_fov and bool(room.sight_is_clear(follower[:2], target[:2]))
        stalled = self.stall.add(follower)
        self.detouring = not shown and (self.detouring or (stalled and truth.distance > self.context.standoff))
        if self.detouring:
            command = detour(drive, scene, self.context.standoff)
            if command is not None:
                return self.limited(*command)
            self.detouring = False
        return self.limited(*plan(law, drive, scene))


@register("pose-feedback")
class PoseFeedbackPolicy(ExpertPolicy):
    feed_forward = False
