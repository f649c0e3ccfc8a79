"""Ground-truth followers: the expert, feedback only, and the paper's law at camera rate.

``expert`` drives the follower law of ``control.py`` on the simulator's truth: the ceiling a
learned follower aims at, which uses the same law on its own estimates. ``pose-feedback``
keeps only the feedback, v = k_d (d - d*), w = k_b b, and shows what the target's velocity
adds; ``copy`` sends the target's velocity as it is — the paper's law at camera rate — and
shows that copying alone drifts.
"""

from __future__ import annotations

from deeptrack_cli.track.continuous.control import TargetEstimate, follow
from deeptrack_cli.track.continuous.policies.base import ServoAction, ServoObservation, ServoPolicy, Truth, register


def estimate_of(truth: Truth) -> TargetEstimate:
    return TargetEstimate(truth.distance, truth.bearing, truth.heading, float(truth.target_velocity[0]))


@register("expert")
class ExpertPolicy(ServoPolicy):
    privileged = True

    def act(self, observation: ServoObservation) -> ServoAction:
        v, w = follow(estimate_of(observation.truth), self.context.standoff)
        return ServoAction(self.context.limits.clip(v, w))


@register("pose-feedback")
class PoseFeedbackPolicy(ServoPolicy):
    privileged = True

    def act(self, observation: ServoObservation) -> ServoAction:
        v, w = follow(estimate_of(observation.truth), self.context.standoff, feed_forward=False)
        return ServoAction(self.context.limits.clip(v, w))


@register("copy")
class CopyPolicy(ServoPolicy):
    privileged = True

    def act(self, observation: ServoObservation) -> ServoAction:
        v_t, w_t = observation.truth.target_velocity
        return ServoAction(self.context.limits.clip(float(v_t), float(w_t)))


