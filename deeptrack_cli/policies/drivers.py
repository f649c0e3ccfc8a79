"""The follower's drivers while a continuous dataset is recorded: the expert perturbed, or a learned follower.

They implement the policy contract but are not in the registry: each is made per recorded
episode from the collection's settings and the episode's own random stream.

A follower that only ever saw the expert's perfect standoff would meet relative poses it
never saw as soon as it errs (the covariate shift DAgger is about). So the recording driver
acts on the truth of a few frames ago (a delay drawn per episode), adds Gaussian noise to
every command, and now and then drives a random excursion for a second or so, which swings
the target towards the edges of the view and the distance off the standoff. In a drawn world
its commands, excursions included, keep clear of walls, obstacles and robots as the expert's do.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from deeptrack_cli.configs.episodes import EpisodeSettings
from deeptrack_cli.control.law import follow
from deeptrack_cli.envs.steering import FOLLOWER_CLEARANCE, FOLLOWER_HORIZON, FOLLOWER_ROBOT_CLEARANCE, steer
from deeptrack_cli.follower import Follower
from deeptrack_cli.policies.base import CONTINUOUS, Action, Policy, PolicyContext, Truth
from deeptrack_cli.policies.planned import truth_estimate

EXCURSION_V = (0.0, 0.5)  # m/s, an excursion's speed range
EXCURSION_W = 0.8  # rad/s, an excursion's turn rate range, either way


class PerturbedExpert(Policy):
    name = "perturbed-expert"
    modes = frozenset({CONTINUOUS})
    privileged = True

    def __init__(self, context: PolicyContext, settings: EpisodeSettings, rng: np.random.Generator):
        super().__init__(context)
        self.settings = settings
        self.rng = rng
        self.delay_ticks = int(rng.integers(0, settings.max_delay_ticks + 1))
        self.truths: deque = deque(maxlen=self.delay_ticks + 1)
        self.excursion: tuple[np.ndarray, int] | None = None  # (velocity, ticks left)

    def act(self, observation, info) -> Action:
        self.truths.append(Truth.of(info))
        velocity = self._excursion()
        if velocity is None:
            velocity = np.array(follow(truth_estimate(self.truths[0]), self.context.standoff))
            velocity += self.rng.normal(0.0, [self.settings.noise_v, self.settings.noise_w])
        if not info["world"].relocates:  # a room with walls: perturbed, yet clear of them, obstacles and robots
            v, w = (float(x) for x in self.limited(*velocity))
            velocity = steer(info["follower_pose"], v, w, info["room"], info["distractors_xy"], FOLLOWER_CLEARANCE,
                             FOLLOWER_HORIZON, FOLLOWER_ROBOT_CLEARANCE)
        return Action(self.limited(*velocity), note="excursion" if self.excursion else "")

    def _excursion(self) -> np.ndarray | None:
        """The excursion's velocity while one runs; a new one starts at the settings' rate."""
        hz = self.context.camera_hz
        if self.excursion is None and self.rng.random() < self.settings.excursion_rate / hz:
            ticks = int(round(self.rng.uniform(*self.settings.excursion_seconds) * hz))
            velocity = np.array([self.rng.uniform(*EXCURSION_V), self.rng.uniform(-EXCURSION_W, EXCURSION_W)])
            self.excursion = (velocity, max(ticks, 1))
        if self.excursion is None:
            return None
        velocity, left = self.excursion
        self.excursion = (velocity, left - 1) if left > 1 else None
        return velocity.copy()


class LearnedDriver(Policy):
    """A learned follower driving while its episode is recorded: DAgger's states are its own.

    What is recorded is the simulator's truth at every frame, so the labels are what the
    expert knows there; the follower's commands only decide which states are visited.
    """

    name = "learned-driver"
    modes = frozenset({CONTINUOUS})

    def __init__(self, context: PolicyContext, model_path: str):
        super().__init__(context)
        self.follower = Follower.load(model_path, context.standoff)

    def reset(self) -> None:
        self.follower.standoff = self.context.standoff
        self.follower.reset()

    def act(self, observation, info) -> Action:
        v, w = self.follower.act(observation["image"], float(observation["time"][0]), observation["own_velocity"])
        return Action(self.limited(v, w))
