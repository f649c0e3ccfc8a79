"""The follower law: feed-forward of the target's velocity plus feedback on its relative pose.

With the target at distance d and bearing b in the follower's frame, heading phi relative to
the follower's and driving v_t, the relative kinematics of two unicycles are

    d' = v_t cos(phi - b) - v cos b
    b' = (v_t sin(phi - b) + v sin b) / d - w.

The law inverts them so that d' = -k_d (d - d*) and b' = -k_b b exactly:

    v = (v_t cos(phi - b) + k_d (d - d*)) / cos b
    w = (v_t sin(phi - b) + v sin b) / d + k_b b

(with phi = 0 and a small b it is the simpler w = w_t + k_b b, v = v_t cos b + k_d (d - d*)).
Without feed-forward it is v = k_d (d - d*), w = k_b b. Whoever supplies the estimate (the
simulator's truth for ``expert``, a network for a learned follower) drives the same law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

K_BEARING = 1.5  # 1/s, rate at which the bearing error is closed
K_DISTANCE = 0.8  # 1/s, rate at which the distance error is closed
MIN_COS = 0.3  # cos b is floored here, so a target far to the side does not ask for huge speeds
MIN_DISTANCE = 0.1  # m, floor of d in the turn-rate term
SEARCH_TURN = 0.4  # rad/s, a follower that lost the target turns towards the side it was last seen on


@dataclass(frozen=True)
class TargetEstimate:
    """Where the target is and how fast it drives, in the follower's frame."""

    distance: float  # m
    bearing: float  # rad, positive left
    heading: float  # rad, the target's heading relative to the follower's
    speed: float  # m/s, the target's forward speed


def follow(target: TargetEstimate, standoff: float, feed_forward: bool = True) -> tuple[float, float]:
    """(v, w) for the follower, before its limits are applied."""
    d, b, phi = target.distance, target.bearing, target.heading
    if not feed_forward:
        return K_DISTANCE * (d - standoff), K_BEARING * b
    v = (target.speed * math.cos(phi - b) + K_DISTANCE * (d - standoff)) / max(math.cos(b), MIN_COS)
    w = (target.speed * math.sin(phi - b) + v * math.sin(b)) / max(d, MIN_DISTANCE) + K_BEARING * b
    return v, w
