"""The paper's 4-step collection protocol (its Figure 6) at one position: what a pair keeps.

The protocol itself is an environment (``envs.pair_protocol``); collecting is running the
``copy`` policy through it and keeping every pair.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from deeptrack_cli.configs.collect import CollectConfig
from deeptrack_cli.data.robot_labels import label_row
from deeptrack_cli.envs.pair_protocol import PairProtocolEnv
from deeptrack_cli.envs.pair_world import pair_world
from deeptrack_cli.envs.rollout import episode_steps
from deeptrack_cli.envs.stop_and_go import PairSpec
from deeptrack_cli.envs.worlds import World
from deeptrack_cli.perception.truth import TrueRobot, truth_perception
from deeptrack_cli.policies import make_policy
from deeptrack_cli.policies.base import policy_context
from deeptrack_cli.sim.scene import Scene
from deeptrack_cli.sim.silhouette import Silhouettes, share_of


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
    robot_labels1: list[tuple]  # every robot I1 shows, one row of data/robot_labels.py's columns each
    robot_labels2: list[tuple]  # ... and I2


def collect_pairs(config: CollectConfig, position: int, world: World | None = None) -> Iterator[PairRecord]:
    """The pairs of one position, in order: the ``copy`` policy in the pair protocol's environment, in the
    position's ``world`` (drawn here when not given).

    A fresh scene, so the result depends on nothing else.
    """
    env = PairProtocolEnv(config)
    silhouettes = Silhouettes(config.sim)
    copy = make_policy("copy", policy_context(PairSpec(config)))
    try:
        options = {"world": world or pair_world(config, position, config.seed)}
        for protocol, answer in episode_steps(env, copy, episode=position, options=options):
            if answer is None:
                break
            step = protocol.pair
            yield PairRecord(
                image1=step.image1, image2=step.image2, label=protocol.true_class, velocity=protocol.command,
                follower_pose=step.follower_pose, target_pose_before=protocol.target_before,
                target_pose_after=step.target_after, target_visible=bool(step.target_mask.any()),
                robot_labels1=frame_labels(protocol.scene, step.ids1, step.robots1, silhouettes),
                robot_labels2=frame_labels(protocol.scene, step.ids2, step.robots2, silhouettes),
            )
    finally:
        env.close()
        silhouettes.close()


def frame_labels(scene: Scene, ids: np.ndarray, robots: Sequence[TrueRobot], silhouettes: Silhouettes
                 ) -> list[tuple]:
    """Every robot whose own pixels one frame of a pair shows, as label rows: the truth's record of the frame
    (``ids``: its body id per pixel; ``robots``: the scene's robots as they stood for it) with each one's visible
    share. Only places and body ids are read from ``scene``, so a pair's first frame is labelled after its second."""
    seen = truth_perception(0.0, ids, robots).robots
    return [label_row(robot, share_of(scene, ids, robot, silhouettes)) for robot in seen]
