"""The learned follower (`deeptrack_cli.Follower`) in the simulator, and its ablation.

``follower`` reads the target's pose and velocity from the camera alone and drives the
expert's law on them; ``follower-no-ff`` is the same network with the velocity feed-forward
switched off, which says what Deep-Track's idea (the target's velocity from two frames) is
worth to a follower; ``follower-unfiltered`` drives the law on each reading as it comes,
without the Kalman filter over time, which says what the filter is worth.
"""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.errors import UserInputError
from deeptrack_cli.follower import Follower
from deeptrack_cli.track.continuous.policies.base import (
    ServoAction,
    ServoContext,
    ServoObservation,
    ServoPolicy,
    register,
)


@register("follower")
class FollowerPolicy(ServoPolicy):
    feed_forward = True
    filtered = True
    needs_model = True

    def __init__(self, context: ServoContext):
        super().__init__(context)
        self.follower = self.load(context.model_path, context.standoff)

    @classmethod
    def load(cls, path: str | None, standoff: float | None = None) -> Follower:
        if not path:
            raise UserInputError(f"policy {cls.name!r} needs --model with a follower checkpoint "
                                 "(`deeptrack train --data <continuous dataset>`, or models/follower.pt)")
        return Follower.load(path, standoff, cls.feed_forward, cls.filtered)

    @classmethod
    def check_setup(cls, model_path: str | None, classes: np.ndarray) -> None:
        cls.load(model_path)

    @property
    def network_seconds(self) -> float:
        return self.follower.network_seconds

    def reset(self) -> None:
        self.follower.standoff = self.context.standoff  # each episode's set-point
        self.follower.reset()

    def act(self, observation: ServoObservation) -> ServoAction:
        frame = observation.frames.back(0)
        v, w = self.follower.act(frame.image, frame.time, observation.own_velocity)
        reading, target = self.follower.reading, self.follower.estimate  # what it read, what the law drove on
        if reading is None:
            note = "waiting for frames"
        elif target is None:
            note = f"seen {reading.visible:.2f}: not found yet"
        else:
            note = (f"seen {reading.visible:.2f} d {target.distance:.2f} b {math.degrees(target.bearing):+.0f}"
                    f" h {math.degrees(target.heading):+.0f} v {target.speed:.2f} w {reading.turn_rate:+.2f}")
        return ServoAction(self.context.limits.clip(v, w), note=note)


@register("follower-no-ff")
class FollowerFeedbackOnly(FollowerPolicy):
    feed_forward = False


@register("follower-unfiltered")
class FollowerUnfiltered(FollowerPolicy):
    filtered = False
