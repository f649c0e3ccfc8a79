"""Today's pair network on the pipeline: the network's reading -> the tracker of every robot -> the planner.

``network-follower`` runs the follower checkpoint the ``follower`` policy runs (models/follower.pt), read
through ``pair_perception.PairPerceiver``: each frame's record holds the network's one robot (scored by
its probability that the target is in view), the robots the OpenCV detector finds (weak sightings, which
keep a track but start none) and, for a network with the free-range head, its scan. The record goes
through the same pipeline as the detector follower's (``deeptrack_cli/pipeline.py``): the tracker with
the network's spread (``NETWORK_TRACKER``), the target's track starting on the network's first
confident reading, and the expert's planner on the follower's own scan map. What separates it from
``follower`` (the law and the look-ahead rules on one filtered reading) is the tracker and the planner;
from ``detector-follower``, the perception.
"""

from __future__ import annotations

import numpy as np

from deeptrack_cli.configs.network import FREE_RANGE_BINS, FREE_RANGE_SCALE
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.follower import load_pair_network
from deeptrack_cli.pair_perception import PairPerceiver
from deeptrack_cli.perception.record import Perception
from deeptrack_cli.planning.config import NETWORK_PLANNER
from deeptrack_cli.policies.base import Policy, PolicyContext, register
from deeptrack_cli.policies.detected import DetectorFollowerPolicy
from deeptrack_cli.tracking.config import NETWORK_TRACKER


@register("network-follower")
class NetworkFollowerPolicy(DetectorFollowerPolicy):
    """The pair network's reading through the tracker and the planner (the module's text)."""

    law_on_sighting = True  # the network's reading is good on its own: the law's feedback on it

    def __init__(self, context: PolicyContext):
        Policy.__init__(self, context)
        predictor, gap_seconds, _ = self.load(context)
        self._wheels_and_planner(context, FREE_RANGE_SCALE, FREE_RANGE_BINS, (NETWORK_PLANNER, NETWORK_TRACKER))
        self.perceiver = PairPerceiver(predictor, gap_seconds, context.camera, self.bearings)

    @classmethod
    def load(cls, context: PolicyContext):
        if not context.model_path:
            raise UserInputError(f"policy {cls.name!r} needs --model with a follower checkpoint "
                                 "(`deeptrack train --data <continuous dataset>`, or models/follower.pt)")
        return load_pair_network(context.model_path)

    @property
    def network_seconds(self) -> float:
        return self.perceiver.predictor.seconds

    def reset(self) -> None:
        super().reset()
        self.perceiver.reset()

    def target_choice(self) -> None:
        """The target's track starts on the network's first confident reading: the network reads the target and no
        other robot (the episode's box of it is not asked: the network's sighting has none)."""
        return None

    def expected(self) -> np.ndarray | None:
        """Where the target's track put it at the last frame, for a network that takes a hint (else None)."""
        if not self.perceiver.predictor.takes_hint:
            return None
        target = self.tracker.target
        if target is None:
            return np.zeros(3, np.float32)
        forward, left = target.position()
        return np.array([np.hypot(forward, left), np.arctan2(left, forward), 1.0], np.float32)

    def perceive(self, observation, info, now: float) -> Perception | None:
        """The network's record of this frame (None while it gathers its first pair)."""
        return self.perceiver.perceive(observation["image"], now, np.asarray(observation["own_velocity"], float),
                                       self.expected())
