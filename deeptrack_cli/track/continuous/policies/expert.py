"""Ground-truth followers: feed-forward of the target's velocity plus feedback on its pose.

With the target at distance d and bearing b in the follower's frame, heading phi relative to
the follower's and driving v_t, the relative kinematics of two unicycles are

    d' = v_t cos(phi - b) - v cos b
    b' = (v_t sin(phi - b) + v sin b) / d - w.

``expert`` inverts them so that d' = -k_d (d - d*) and b' = -k_b b exactly:

    v = (v_t cos(phi - b) + k_d (d - d*)) / cos b
    w = (v_t sin(phi - b) + v sin b) / d + k_b b,

within the follower's limits: the ceiling a learned follower aims at (with phi = 0 and small
b it is the simpler w = w_t + k_b b, v = v_t cos b + k_d (d - d*) of the first check).
``pose-feedback`` keeps only the feedback, v = k_d (d - d*), w = k_b b, and shows what the
target's velocity adds; ``copy`` sends the target's velocity as it is — the paper's law at
camera rate — and shows that copying alone drifts.
"""

from __future__ import annotations

import math

from deeptrack_cli.track.continuous.policies.base import ServoAction, ServoObservation, ServoPolicy, Truth, register

K_BEARING = 1.5  # 1/s, rate at which the bearing error is closed
K_DISTANCE = 0.8  # 1/s, rate at which the distance error is closed
MIN_COS = 0.3  # cos b is floored here, so a target far to the side does not ask for huge speeds


def expert_velocity(truth: Truth, standoff: float) -> tuple[float, float]:
    """(v, w) that move with the target and close both errors at their rates."""
    v_t = float(truth.target_velocity[0])
    d, b, phi = truth.distance, truth.bearing, truth.heading
    v = (v_t * math.cos(phi - b) + K_DISTANCE * (d - standoff)) / max(math.cos(b), MIN_COS)
    w = (v_t * math.sin(phi - b) + v * math.sin(b)) / max(d, 0.1) + K_BEARING * b
    return v, w


@register("expert")
class ExpertPolicy(ServoPolicy):
    privileged = True

    def act(self, observation: ServoObservation) -> ServoAction:
        return ServoAction(self.context.limits.clip(*expert_velocity(observation.truth, self.context.standoff)))


@register("pose-feedback")
class PoseFeedbackPolicy(ServoPolicy):
    privileged = True

    def act(self, observation: ServoObservation) -> ServoAction:
        truth = observation.truth
        v, w = K_DISTANCE * (truth.distance - self.context.standoff), K_BEARING * truth.bearing
        return ServoAction(self.context.limits.clip(v, w))


@register("copy")
class CopyPolicy(ServoPolicy):
    privileged = True

    def act(self, observation: ServoObservation) -> ServoAction:
        v_t, w_t = observation.truth.target_velocity
        return ServoAction(self.context.limits.clip(float(v_t), float(w_t)))
