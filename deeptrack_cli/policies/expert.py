"""Ground-truth followers at camera rate: the expert and feedback only.

``expert`` drives the follower law of ``control/law.py`` on the simulator's truth: the ceiling
a learned follower aims at, which uses the same law on its own estimates. ``pose-feedback``
keeps only the feedback, v = k_d (d - d*), w = k_b b, and shows what the target's velocity
adds (``copy``, in copy.py, sends the target's velocity alone).
"""

from __future__ import annotations

from deeptrack_cli.control.law import TargetEstimate, follow
from deeptrack_cli.envs.steering import FOLLOWER_CLEARANCE, FOLLOWER_HORIZON, FOLLOWER_ROBOT_CLEARANCE, steer
from deeptrack_cli.policies.base import CONTINUOUS, Action, Policy, Truth, register


def estimate_of(truth: Truth) -> TargetEstimate:
    return TargetEstimate(truth.distance, truth.bearing, truth.heading, float(truth.target_velocity[0]))


@register("expert")
class ExpertPolicy(Policy):
    modes = frozenset({CONTINUOUS})
    privileged = True
    feed_forward = True

    def act(self, observation, info) -> Action:
        v, w = follow(estimate_of(Truth.of(info)), self.context.standoff, feed_forward=self.feed_forward)
        if "room" in info:  # a drawn world: keep clear of walls, obstacles and robots, as it knows them
            v, w = (float(x) for x in self.limited(v, w))
            v, w = steer(info["follower_pose"], v, w, info["room"], info["distractors_xy"], FOLLOWER_CLEARANCE,
                         FOLLOWER_HORIZON, FOLLOWER_ROBOT_CLEARANCE)
        return Action(self.limited(v, w))


@register("pose-feedback")
class PoseFeedbackPolicy(ExpertPolicy):
    feed_forward = False
