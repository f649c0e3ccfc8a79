"""The collection's protocol at one position (the paper's Figure 6), as an environment.

The same stop-and-go step as `deeptrack/StopAndGo-v0` — capture I1, the target drives one
step while the follower stands, capture I2, the follower drives its answer — with what a
collection needs instead of a closed loop: before every pair the target is put back at the
position's exact placement, a follower near a wall starts the pair from a free spot of the
room, and the target's command is drawn per pair (uniform over the ranges, or an exact class)
from the position's own stream. Nothing is lost or judged: the episode is the position's
pairs. `collect` runs it with the ``copy`` policy (step 4: the follower drives what the
target drove) and keeps each pair. How the pairs are set up is the world's (``envs.pair_world``):
relocated in the empty room, fitted among obstacles and distractors in a drawn one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.domain.classes import nearest_class
from deeptrack_cli.envs.base import SceneEnv
from deeptrack_cli.envs.pair_world import pair_rules, pair_world
from deeptrack_cli.envs.stop_and_go import pair_spaces
from deeptrack_cli.sim.pose import relative
from deeptrack_cli.sim.world import follower_half
from deeptrack_cli.streams import PAIR_POSITION, stream


def position_rng(seed: int, position: int) -> np.random.Generator:
    """The random stream of one position: independent of which worker runs it, or when."""
    return stream(seed, position, PAIR_POSITION)


class PairProtocolEnv(SceneEnv):
    """``reset(seed=s, options={"episode": position})`` starts a position's pairs; one step is one pair."""

    metadata = {"render_modes": [], "render_fps": 2}
    reset_options = ("episode", "world")  # world: the position's World when already built (the collection's)

    def __init__(self, config: CollectConfig):
        super().__init__()
        self.config = config
        self.action_space, self.observation_space, self.top = pair_spaces(config, config.pairs_per_position)
        self.episode = None  # a collection keeps its pairs, not an episode record
        self.done = True

    @property
    def task(self) -> dict[str, float]:
        return {"start_distance": math.hypot(*self.placement)}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        seed = self.checked_reset(seed, options)
        super().reset(seed=seed)
        options = options or {}
        self.position = int(options.get("episode", 0))
        self.placement = self.config.placements()[self.position]
        seed = self.config.seed if seed is None else seed
        self.rng = position_rng(seed, self.position)
        world = options.get("world") or pair_world(self.config, self.position, seed)
        self.rules = pair_rules(self.config, self.placement, world)
        self.open_scene(self.config.sim, world.layout)
        self.scene.follower.place(self.rules.start(self.rng))
        self.pairs, self.own, self.done = 0, np.zeros(2), False
        self._target_half()
        return self._observation(), self._info()

    def step(self, action):
        if self.done:
            raise RuntimeError("the position's pairs are done (or never began): call reset() first")
        velocity = self.checked_action(action)
        self.own = np.minimum(np.maximum(velocity, -self.top), self.top)
        follower_half(self.scene, self.own, self.config.step_seconds)
        self.pairs += 1
        self.done = self.pairs == self.config.pairs_per_position
        if not self.done:
            self._target_half()
        return self._observation(), 0.0, False, self.done, self._info()

    def _target_half(self) -> None:
        self.target_before, self.command, self.pair = self.rules.next_pair(self.scene, self.rng)
        self.true_class = int(nearest_class(np.asarray(self.config.classes), self.command)[0])

    def _observation(self) -> dict[str, np.ndarray]:
        return {"image": np.stack([self.pair.image1, self.pair.image2]), "own_velocity": self.own.copy(),
                "time": np.array([self.pairs * self.config.step_seconds])}

    def _info(self) -> dict[str, Any]:
        rel = relative(self.scene.follower.pose(), self.scene.target.pose())
        return {"episode_index": self.position, "pair": self.pairs, "target_velocity": np.array(self.command),
                "true_class": self.true_class, "distance_m": math.hypot(rel[0], rel[1]),
                "bearing_rad": math.atan2(rel[1], rel[0]), "relative_heading_rad": float(rel[2]),
                "visible": bool(self.pair.target_mask.any())}

    def annotate(self, answer, marks=(), path=None) -> None:
        """A collection draws nothing: the answer is the copied command."""
