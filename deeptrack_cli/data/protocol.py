"""The paper's 4-step collection protocol (its Figure 6) at one position."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.domain.classes import nearest_class
from deeptrack_cli.sim.pose import compose
from deeptrack_cli.sim.scene import Scene
from deeptrack_cli.sim.world import find_room, pair_has_room, protocol_step


@dataclass
class PairRecord:
    """One labelled pair and the ground truth around it."""

    image1: np.ndarray
    image2: np.ndarray
    label: int
    velocity: np.ndarray  # (2,) the command sent to the target, [v, w]
    follower_pose: np.ndarray  # (3,) where the follower stood for both frames
    target_pose_before: np.ndarray
    target_pose_after: np.ndarray
    target_visible: bool  # the target's mask in I2 is not empty


def position_rng(seed: int, position: int) -> np.random.Generator:
    """The random stream of one position: independent of which worker runs it, or when."""
    return np.random.default_rng([seed, position])


def sample_velocity(config: CollectConfig, rng: np.random.Generator) -> np.ndarray:
    """A target command: uniform over the ranges (v low end excluded), or an exact class."""
    if config.sampling == "classes":
        return np.asarray(config.classes[int(rng.integers(len(config.classes)))], dtype=np.float64)
    (v_lo, v_hi), (w_lo, w_hi) = config.v_range, config.w_range
    return np.array([v_hi - rng.uniform(0.0, v_hi - v_lo), rng.uniform(w_lo, w_hi)])


def has_room(config: CollectConfig, follower_pose: np.ndarray, placement: tuple[float, float]) -> bool:
    """True when the follower and the target, with its longest step, stay clear of the walls.

    The follower captures both frames before it moves, so only its footprint needs room.
    """
    sim = config.sim
    target = compose(follower_pose, *placement)
    return pair_has_room(sim.arena, sim.robot, follower_pose, target, 0.0, config.longest_step_m)


def free_spot(config: CollectConfig, rng: np.random.Generator, placement: tuple[float, float]) -> np.ndarray:
    """A random follower pose from which the pair at ``placement`` has room."""
    rel = np.array([placement[0], placement[1], 0.0])
    return find_room(rng, config.sim.arena, config.sim.robot, rel, 0.0, config.longest_step_m)


def collect_pairs(config: CollectConfig, position: int, placement: tuple[float, float]) -> Iterator[PairRecord]:
    """The pairs of one position, in order; a fresh scene, so the result depends on nothing else."""
    rng = position_rng(config.seed, position)
    table = np.asarray(config.classes)
    with Scene(config.sim) as scene:
        scene.follower.place(free_spot(config, rng, placement))
        for _ in range(config.pairs_per_position):
            if not has_room(config, scene.follower.pose(), placement):
                scene.follower.place(free_spot(config, rng, placement))
            before = scene.place_target_relative(*placement)
            velocity = sample_velocity(config, rng)
            # I1, the target drives, I2, and the follower drives the same velocity (step 4)
            step = protocol_step(scene, velocity, config.step_seconds, lambda *_, answer=velocity: answer)
            yield PairRecord(
                image1=step.image1, image2=step.image2, label=int(nearest_class(table, velocity)[0]),
                velocity=velocity, follower_pose=step.follower_pose,
                target_pose_before=before, target_pose_after=step.target_after,
                target_visible=bool(step.target_mask.any()),
            )
