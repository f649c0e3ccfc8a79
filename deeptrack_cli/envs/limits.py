"""What the follower may be commanded: the continuous environment's action box."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.sim import RobotConfig


@dataclass(frozen=True)
class FollowerLimits:
    v_min: float  # m/s (negative: it may back off)
    v_max: float  # m/s
    w_max: float  # rad/s, either way

    def clip(self, v: float, w: float) -> np.ndarray:
        return np.array([min(max(v, self.v_min), self.v_max), min(max(w, -self.w_max), self.w_max)])


def top_speeds(robot: RobotConfig) -> FollowerLimits:
    """The robot's own top speeds either way: what the paper's protocol may send it (its step 4)."""
    top_w = 2 * robot.max_linear_speed / robot.wheel_separation
    return FollowerLimits(-robot.max_linear_speed, robot.max_linear_speed, top_w)
