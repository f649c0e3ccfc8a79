"""The expert's pipeline (truth perception -> tracker -> planner) in the closed loop, and what it is given."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import deeptrack_cli  # noqa: F401
from deeptrack_cli.envs.rollout import rollout
from deeptrack_cli.policies import make_policy
from deeptrack_cli.track.continuous.session import policy_context

SHORT = dict(image_size="80x60", seconds=12.0)


def run(world: str, policy_name: str, seed: int, episode: int):
    env = gym.make("deeptrack/Follow-v0", world=world, **SHORT)
    policy = make_policy(policy_name, policy_context(env.unwrapped.follow_spec, None))
    record = rollout(env, policy, seed=seed, episode=episode)
    env.close()
    return record, policy


@pytest.mark.parametrize("world", ["single", "distracted", "ambiguous"])
def test_the_planner_expert_keeps_short_episodes_in_every_drawn_world(world):
    for episode in range(2):
        record, policy = run(world, "planner-expert", 7, episode)
        assert record.lost_reason is None, f"{world} episode {episode} lost: {record.lost_reason}"
        assert policy.tracker.target is not None and policy.tracker.target.last_identity == 0  # never misled


def test_the_planner_policies_drive_the_law_in_the_empty_world_as_the_expert_does():
    records = [run("empty", name, 3, 0)[0] for name in ("expert", "planner-expert", "planner-oracle")]
    for other in records[1:]:
        assert np.array_equal(np.array(other.follower_command), np.array(records[0].follower_command))


def test_an_episode_gives_the_followed_robot_s_box_at_its_start():
    env = gym.make("deeptrack/Follow-v0", world="ambiguous", **SHORT)
    _, info = env.reset(seed=2)
    box = env.unwrapped.task["target_box"]
    assert box == info["perception"].target.box
    x, y, w, h = box
    assert x >= 0 and y >= 0 and x + w <= 80 and y + h <= 60
    env.close()
