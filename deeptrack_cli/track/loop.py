"""One closed-loop episode: the collection protocol with the policy's answer in step 4.

Capture I1; the target drives one step; capture I2; the policy answers a velocity; the
follower drives it. The target is lost when I2 does not show it, or when the distance after
the follower's answer leaves the band around the start distance (the distance at I2, before
the follower has moved, says nothing about tracking: a 4 s step at 0.5 m/s opens it by 2 m).
Nothing is put back, so errors accumulate as on a real robot. When the
pair nears a wall both robots are moved together to a free spot by one rigid transform: their
relative pose, the only thing the loop is about, is untouched.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.domain.classes import nearest_class
from deeptrack_cli.sim import frames
from deeptrack_cli.sim.pose import relative
from deeptrack_cli.sim.scene import Scene
from deeptrack_cli.sim.world import pair_has_room, protocol_step, relocate_pair
from deeptrack_cli.track.policies.base import Action, Observation, Policy

FrameCallback = Callable[[np.ndarray, np.ndarray, "object", int | None], None]


@dataclass
class Episode:
    """What happened, step by step; poses in an unrolled world frame (relocations removed)."""

    placement: tuple[float, float]
    commands: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    predicted: list[int | None] = field(default_factory=list)
    true_class: list[int] = field(default_factory=list)
    relative: list[np.ndarray] = field(default_factory=list)  # target seen from follower, after each step
    follower_path: list[np.ndarray] = field(default_factory=list)  # the start, then after each step
    target_path: list[np.ndarray] = field(default_factory=list)
    lost_reason: str | None = None  # 'out of view', 'distance', or None when tracked to the end
    lost_at: int | None = None  # 1-based step at which the target was lost


def bearing(rel: np.ndarray) -> float:
    """Angle of the target in the follower's frame, positive to the left (REP-103)."""
    return math.atan2(rel[1], rel[0])


def _needs_room(scene: Scene, config: CollectConfig) -> bool:
    """Either robot may drive a whole step next (the follower answers within the same ranges)."""
    sim, travel = config.sim, config.longest_step_m
    return not pair_has_room(sim.arena, sim.robot, scene.follower.pose(), scene.target.pose(), travel, travel)


def run_episode(scene: Scene, config: CollectConfig, policy: Policy, commands: np.ndarray,
                placement: tuple[float, float], start: np.ndarray, rng: np.random.Generator,
                distance_band: float, on_frame: FrameCallback | None = None) -> Episode:
    """Run one episode of ``len(commands)`` steps at most."""
    scene.follower.place(start)
    scene.place_target_relative(*placement)
    start_distance = math.hypot(*placement)
    classes = np.asarray(config.classes)
    unroll = np.eye(3)  # actual world -> unrolled frame
    episode = Episode(placement=placement)
    episode.follower_path.append(scene.follower.pose())
    episode.target_path.append(scene.target.pose())
    policy.reset()
    for step, command in enumerate(commands, start=1):
        if _needs_room(scene, config):
            unroll = unroll @ np.linalg.inv(relocate_pair(scene, rng, config.longest_step_m))
        true_class = int(nearest_class(classes, command)[0])
        action: Action | None = None

        def answer(image1: np.ndarray, image2: np.ndarray, mask: np.ndarray,
                   command=command, true_class=true_class) -> np.ndarray | None:
            nonlocal action  # the policy answers only while it sees the target
            action = policy.act(Observation(image1, image2, np.asarray(command))) if mask.any() else None
            if on_frame:
                on_frame(image2, command, action, true_class)
            return None if action is None else action.velocity

        seen = protocol_step(scene, command, config.step_seconds, answer)
        lost = None if seen.target_mask.any() else "out of view"
        after = relative(scene.follower.pose(), scene.target.pose())
        if not lost and abs(math.hypot(after[0], after[1]) - start_distance) > distance_band * start_distance:
            lost = "distance"  # judged once the follower has answered, as at the end of a step
        episode.commands.append(np.asarray(command))
        episode.actions.append(action.velocity if action else np.zeros(2))
        episode.predicted.append(action.predicted_class if action else None)
        episode.true_class.append(true_class)
        episode.relative.append(after)
        episode.follower_path.append(frames.apply(unroll, scene.follower.pose()))
        episode.target_path.append(frames.apply(unroll, scene.target.pose()))
        if lost:
            episode.lost_reason, episode.lost_at = lost, step
            break
    return episode
