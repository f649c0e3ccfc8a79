"""The learned follower (`deeptrack_cli.Follower`) in the simulator, and its ablation.

``follower`` reads the target's pose and velocity from the camera alone and drives the
expert's law on them; ``follower-no-ff`` is the same network with the velocity feed-forward
switched off, which says what Deep-Track's idea (the target's velocity from two frames) is
worth to a follower; ``follower-unfiltered`` drives the law on each reading as it comes,
without the Kalman filter over time, which says what the filter is worth (and, with no
prediction to gate on, without association); ``follower-no-association`` takes every reading
the network makes, of whichever robot (today's follower before association), which says what
the association is worth among look-alikes (docs/worlds.md); ``follower-no-avoidance`` drives
the law straight at the target whatever its free-range scans show, and
``follower-true-free-range`` (privileged) takes the simulator's true free range in place of its
network's, which says what a perfect reading of the way would give.

For the videos, ``drawn_boxes()`` gives what the newest frame's association weighed: every
robot the detector found, and which one it took for the target.
"""

from __future__ import annotations

import math

import numpy as np

from deeptrack_cli.control.association import DETECTOR
from deeptrack_cli.envs.overlay import MarkedBox
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.follower import Follower
from deeptrack_cli.policies.base import CONTINUOUS, NO_AIM, Action, Policy, PolicyContext, aim_at, register


@register("follower")
class FollowerPolicy(Policy):
    modes = frozenset({CONTINUOUS})
    feed_forward = True
    filtered = True
    associate = True
    avoid = True
    needs_model = True

    def __init__(self, context: PolicyContext):
        super().__init__(context)
        self.follower = self.load(context.model_path, context.standoff)

    @classmethod
    def load(cls, path: str | None, standoff: float | None = None) -> Follower:
        if not path:
            raise UserInputError(f"policy {cls.name!r} needs --model with a follower checkpoint "
                                 "(`deeptrack train --data <continuous dataset>`, or models/follower.pt)")
        return Follower.load(path, standoff, cls.feed_forward, cls.filtered, cls.associate, cls.avoid)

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
        before = self.follower.estimate
        v, w = self.follower.act(observation["image"], float(observation["time"][0]), observation["own_velocity"],
                                 self.free_range(info))
        reading, target = self.follower.reading, self.follower.estimate  # what it read, what the law drove on
        # the law drove on a new estimate at this frame (a reading or a coast); else it waits or searches
        aim = NO_AIM if target is None or target is before else aim_at(target.distance, target.bearing)
        if reading is None:
            note = "waiting for frames"
        elif target is None:
            note = f"seen {reading.visible:.2f}: not found yet"
        else:
            note = (f"seen {reading.visible:.2f} d {target.distance:.2f} b {math.degrees(target.bearing):+.0f}"
                    f" h {math.degrees(target.heading):+.0f} v {target.speed:.2f} w {reading.turn_rate:+.2f}")
        association = self.follower.last_association
        if association is not None:
            chosen = association.chosen
            note += f"  [{'coast' if chosen is None else chosen.source}]"
        return Action(self.limited(v, w), detection=None if association is None else association.box, note=note,
                      aim=aim)

    def free_range(self, info) -> np.ndarray | None:
        """A scan to take in place of the network's (None: the network's own, where it reads one)."""
        return None

    def drawn_boxes(self) -> list[tuple[tuple[int, int, int, int], str]]:
        """(box, label) px of the newest frame's candidates: 'target' for the one the association took
        for the target (the detector's, or the detector's box under the network's reading), 'other'
        for every other robot the detector found; empty when it did not associate."""
        association = self.follower.last_association
        if association is None:
            return []
        taken = association.box
        return [(c.box, "target" if c.box == taken else "other") for c in association.candidates
                if c.source == DETECTOR]

    def video_marks(self) -> tuple[MarkedBox, ...]:
        """The video's marks: the robot the association took for the target drawn thick, every other one thin."""
        return tuple(MarkedBox(tuple(float(v) for v in box), label, followed=label == "target")
                     for box, label in self.drawn_boxes())


@register("follower-no-ff")
class FollowerFeedbackOnly(FollowerPolicy):
    feed_forward = False


@register("follower-unfiltered")
class FollowerUnfiltered(FollowerPolicy):
    filtered = False


@register("follower-no-association")
class FollowerWithoutAssociation(FollowerPolicy):
    associate = False


@register("follower-no-avoidance")
class FollowerWithoutAvoidance(FollowerPolicy):
    avoid = False


@register("follower-true-free-range")
class FollowerOnTrueFreeRange(FollowerPolicy):
    privileged = True

    def free_range(self, info) -> np.ndarray | None:
        floor = info["perception"].free_floor  # the truth's scan of this frame (None in the empty world)
        return None if floor is None else floor.ranges
