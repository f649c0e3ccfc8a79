"""Followers that drive by the planner (``planning/``): the expert's pipeline and its ablations.

``planner-oracle`` plans on the whole truth: the target's and every other robot's pose and
command (predicted along their turns), and the room. ``planner-target-only`` plans on the
target's truth alone, with no map and no other robots: what the map and the other robots are
worth to the planner. In the empty world there is nothing to plan round, and every one of them
drives the follower law on its estimate, as the expert always has there.
"""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.control.law import TargetEstimate, follow
from deeptrack_cli.planning.config import PlannerConfig
from deeptrack_cli.planning.planner import Planner, turn_path
from deeptrack_cli.planning.scene import Drive, PlanScene
from deeptrack_cli.policies.base import CONTINUOUS, Action, Policy, PolicyContext, Truth, aim_at, register

TURN_FADE = 2.0  # s: a robot's predicted turn rate fades as exp(-t / TURN_FADE)


def truth_estimate(truth: Truth) -> TargetEstimate:
    return TargetEstimate(truth.distance, truth.bearing, truth.heading, float(truth.target_velocity[0]))


class PlannedPolicy(Policy):
    modes = frozenset({CONTINUOUS})
    privileged = True
    uses_map = True
    uses_others = True

    def __init__(self, context: PolicyContext, config: PlannerConfig = PlannerConfig()):
        super().__init__(context)
        self.config = config
        self.planner: Planner | None = None
        self.last_plan = None

    def reset(self) -> None:
        if self.planner is not None:
            self.planner.reset()
        self.last_plan = None

    def _planner(self, info) -> Planner:
        if self.planner is None:
            robot, limits = info["robot"], self.context.limits
            drive = Drive(limits.v_min, limits.v_max, limits.w_max, robot.max_wheel_accel, robot.wheel_separation / 2)
            self.planner = Planner(drive, self.config)
        return self.planner

    def act(self, observation, info) -> Action:
        truth = Truth.of(info)
        aim = aim_at(truth.distance, truth.bearing)
        law = self.limited(*follow(truth_estimate(truth), self.context.standoff))
        if "room" not in info:
            return Action(law, aim=aim)
        planner = self._planner(info)
        pose = np.asarray(info["follower_pose"], dtype=np.float64)
        target = np.asarray(info["target_pose"], dtype=np.float64)
        v, w = info["driving"][0]
        others = np.zeros((0, len(planner.times), 2))
        if self.uses_others:
            others = np.array([turn_path(p[:2], p[2], dv, dw, planner.times, TURN_FADE)
                               for p, (dv, dw) in zip(info["distractor_poses"], info["driving"][1:], strict=True)
                               ]).reshape(-1, len(planner.times), 2)
        scene = PlanScene(pose, np.asarray(observation["own_velocity"], dtype=np.float64), self.context.standoff,
                          self.context.distance_band, math.radians(self.context.camera.hfov_deg) / 2,
                          turn_path(target[:2], target[2], v, w, planner.times, TURN_FADE), others,
                          info["room"] if self.uses_map else None, law)
        self.last_plan = planner.plan(scene)
        return Action(self.limited(*self.last_plan.command), aim=aim)


@register("planner-oracle")
class PlannerOraclePolicy(PlannedPolicy):
    pass


@register("planner-target-only")
class PlannerTargetOnlyPolicy(PlannedPolicy):
    uses_map = False
    uses_others = False
