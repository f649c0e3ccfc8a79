"""The learned follower (`deeptrack_cli.Follower` on a follower checkpoint) in the simulator, and its ablations.

``follower`` runs the pair network of a follower checkpoint (models/follower.pt) through the
pipeline (``deeptrack_cli/pipeline.py``): each frame's record holds the network's one robot
(scored by its probability that the target is in view), the robots the OpenCV detector finds (weak
sightings, which keep a track but start none) and, for a network with the free-range head, its
scan; the tracker of every robot with the network's spread (``NETWORK_TRACKER``), the target's
track starting on the network's first confident reading; and the expert's planner, the law first,
on the follower's own scan map. What separates it from ``detector-follower`` is the perception.
Its old name ``network-follower`` is still accepted (configs/track.py).

The ablations say what each part is worth: ``follower-no-ff`` drives the law without the target's
velocity (Deep-Track's idea: the target's motion from frames); ``follower-unfiltered`` takes each
robot to be the sighting nearest where it was last seen, standing still (no motion model, no
coasting: tracking/nearest.py); ``follower-no-association`` opens the tracker's gate, so the
target's track takes whichever robot the network reads; ``follower-no-avoidance`` plans on open
floor whatever the scans show; ``follower-true-free-range`` (privileged) takes the simulator's
true free range in place of its network's.
"""

from __future__ import annotations

import numpy as np

from deeptrack_cli.configs.pipeline import planner_config, tracker_config
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.follower import load_pair_network, network_hint, pair_network_pipeline
from deeptrack_cli.perception.record import Perception
from deeptrack_cli.pipeline import Ablation
from deeptrack_cli.planning.config import NETWORK_PLANNER
from deeptrack_cli.planning.planner import Wheels
from deeptrack_cli.policies.base import Policy, PolicyContext, register
from deeptrack_cli.policies.detected import DetectorFollowerPolicy
from deeptrack_cli.tracking.config import NETWORK_TRACKER


@register("follower")
class FollowerPolicy(DetectorFollowerPolicy):
    """The pair network's reading through the tracker and the planner (the module's text)."""

    parts = Ablation()

    def __init__(self, context: PolicyContext):
        Policy.__init__(self, context)
        predictor, gap_seconds, _ = self.load(context)
        self.perceiver, self.pipeline = pair_network_pipeline(
            predictor, gap_seconds, context.camera, self.parts, tracker_config(context.tracker, NETWORK_TRACKER),
            planner_config(context.planner, NETWORK_PLANNER), limits=context.limits)
        self.wheels = Wheels(self.pipeline.drive)
        self.bearings = self.pipeline.bearings

    @classmethod
    def load(cls, context: PolicyContext):
        if not context.model_path:
            raise UserInputError(f"policy {cls.name!r} needs --model with a follower checkpoint "
                                 "(`deeptrack train --data <continuous dataset>`, or models/follower.pt)")
        return load_pair_network(context.model_path)

    @property
    def network_seconds(self) -> float:
        return self.perceiver.predictor.seconds

    def target_choice(self) -> None:
        """The target's track starts on the network's first confident reading: the network reads the target and no
        other robot (the episode's box of it is not asked: the network's sighting has none)."""
        return None

    def perceive(self, observation, info, now: float) -> Perception | None:
        """The network's record of this frame (None while it gathers its first pair)."""
        return self.perceiver.perceive(observation["image"], now, np.asarray(observation["own_velocity"], float),
                                       network_hint(self.perceiver, self.tracker, self.parts), self.free_range(info))

    def free_range(self, info) -> np.ndarray | None:
        """A scan to take in place of the network's (None: the network's own, where it reads one)."""
        return None


@register("follower-no-ff")
class FollowerFeedbackOnly(FollowerPolicy):
    parts = Ablation(feed_forward=False)


@register("follower-unfiltered")
class FollowerUnfiltered(FollowerPolicy):
    parts = Ablation(filtered=False)


@register("follower-no-association")
class FollowerWithoutAssociation(FollowerPolicy):
    parts = Ablation(associate=False)


@register("follower-no-avoidance")
class FollowerWithoutAvoidance(FollowerPolicy):
    parts = Ablation(avoid=False)


@register("follower-true-free-range")
class FollowerOnTrueFreeRange(FollowerPolicy):
    privileged = True

    def free_range(self, info) -> np.ndarray | None:
        floor = info["perception"].free_floor  # the truth's scan of this frame (None in the empty world)
        return None if floor is None else floor.ranges
