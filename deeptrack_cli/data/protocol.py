"""The paper's 4-step collection protocol (its Figure 6) at one position."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.data.classes import nearest_class
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.sim.pose import compose
from deeptrack_cli.sim.scene import Scene

ROBOT_RADIUS = 0.18  # m, the Kobuki base and bumper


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


def _inside(point: np.ndarray, limit: float) -> bool:
    return bool(abs(point[0]) <= limit and abs(point[1]) <= limit)


def has_room(config: CollectConfig, follower_pose: np.ndarray, placement: tuple[float, float]) -> bool:
    """True when both robots and the target's longest step stay clear of the walls."""
    half = config.sim.arena.size / 2 - config.sim.arena.margin
    reach = config.v_range[1] * config.step_seconds + ROBOT_RADIUS
    target = compose(follower_pose, *placement)
    return _inside(follower_pose, half - ROBOT_RADIUS) and _inside(target, half - reach)


def free_spot(config: CollectConfig, rng: np.random.Generator, placement: tuple[float, float]) -> np.ndarray:
    """A random follower pose from which the pair has room (rejection sampling)."""
    half = config.sim.arena.size / 2
    for _ in range(10_000):
        pose = np.array([rng.uniform(-half, half), rng.uniform(-half, half), rng.uniform(-np.pi, np.pi)])
        if has_room(config, pose, placement):
            return pose
    raise UserInputError(
        f"the arena ({config.sim.arena.size} m) has no room for placement {placement}; "
        "use a larger arena or nearer placements"
    )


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
            follower_pose = scene.follower.pose()
            image1, _ = scene.capture()  # step 1: the follower captures I1
            velocity = sample_velocity(config, rng)
            scene.drive(scene.target, *velocity, config.step_seconds)  # step 2: the target moves
            after = scene.target.pose()
            image2, mask = scene.capture()  # step 3: the follower captures I2
            scene.drive(scene.follower, *velocity, config.step_seconds)  # step 4: the follower follows
            yield PairRecord(
                image1=image1, image2=image2, label=int(nearest_class(table, velocity)[0]),
                velocity=velocity, follower_pose=follower_pose,
                target_pose_before=before, target_pose_after=after, target_visible=bool(mask.any()),
            )
