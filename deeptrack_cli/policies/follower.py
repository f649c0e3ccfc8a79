"""The learned follower (`deeptrack_cli.Follower`) in the simulator, and its ablation.

``follower`` reads the target's pose and velocity from the camera alone and drives the
expert's law on them; ``follower-no-ff`` is the same network with the velocity feed-forward
switched off, which says what Deep-Track's idea (the target's velocity from two frames) is
worth to a follower; ``follower-unfiltered`` drives the law on each reading as it comes,
without the Kalman filter over time, which says what the filter is worth.
"""

from __future__ import annotations

import math

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.follower import Follower
from deeptrack_cli.policies.base import CONTINUOUS, Action, Policy, PolicyContext, register


@register("follower")
class FollowerPolicy(Policy):
    modes = frozenset({CONTINUOUS})
    feed_forward = True
    filtered = True
    needs_model = True

    def __init__(self, context: PolicyContext):
        super().__init__(context)
        self.follower = self.load(context.model_path, context.standoff)

    @classmethod
    def load(cls, path: str | None, standoff: float | None = None) -> Follower:
        if not path:
            raise UserInputError(f"policy {cls.name!r} needs --model with a follower checkpoint "
                                 "(`deeptrack train --data <continuous dataset>`, or models/follower.pt)")
        return Follower.load(path, standoff, cls.feed_forward, cls.filtered)

    @classmethod
    def check_setup(cls, context: PolicyContext) -> None:
        cls.load(context.model_path)

    @property
    def network_seconds(self) -> float:
        return self.follower.network_seconds

    def reset(self) -> None:
        self.follower.standoff = self.context.standoff  # each episode's set-point
        self.follower.reset()

    def act(self, observation, info) -> Action:
        v, w = self.follower.act(observation["image"], float(observation["time"][0]), observation["own_velocity"])
        reading, target = self.follower.reading, self.follower.estimate  # what it read, what the law drove on
        if reading is None:
            note = "waiting for frames"
        elif target is None:
            note = f"seen {reading.visible:.2f}: not found yet"
        else:
            note = (f"seen {reading.visible:.2f} d {target.distance:.2f} b {math.degrees(target.bearing):+.0f}"
                    f" h {math.degrees(target.heading):+.0f} v {target.speed:.2f} w {reading.turn_rate:+.2f}")
        return Action(self.limited(v, w), note=note)


@register("follower-no-ff")
class FollowerFeedbackOnly(FollowerPolicy):
    feed_forward = False


@register("follower-unfiltered")
class FollowerUnfiltered(FollowerPolicy):
    filtered = False
