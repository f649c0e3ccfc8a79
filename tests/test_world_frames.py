"""Every world, `empty` included, is built from its WorldSpec and shows the frames it showed before there was one
world type (pinned at commit 1660923, per numeric platform: tests/pins.py)."""

from __future__ import annotations

import hashlib

import gymnasium as gym
import numpy as np
import pytest

import deeptrack_cli  # noqa: F401  (registers the gymnasium ids)
from deeptrack_cli.configs.world import WORLDS, WorldSpec
from tests.pins import pins

PIN_FILE = "world_frame_fingerprints.json"


def frames_hash(world: str) -> str:
    """The first 9 frames of episodes 0 and 1 of seed 7 at 64x48, the follower driving a fixed arc."""
    digest = hashlib.sha256()
    env = gym.make("deeptrack/Follow-v0", world=world, seed=7, image_size="64x48", seconds=5.0)
    try:
        for episode in (0, 1):
            observation, _info = env.reset(options={"episode": episode})
            digest.update(observation["image"].tobytes())
            for _ in range(8):
                observation, *_ = env.step(np.array([0.2, 0.1]))
                digest.update(observation["image"].tobytes())
    finally:
        env.close()
    return digest.hexdigest()


@pytest.mark.parametrize("world", sorted(WORLDS))
def test_each_world_shows_the_frames_it_showed_before(world):
    assert frames_hash(world) == pins(PIN_FILE)[world]


@pytest.mark.parametrize("world", sorted(WORLDS))
def test_the_episode_runs_in_the_world_its_spec_builds(world):
    env = gym.make("deeptrack/Follow-v0", world=world, seed=7, image_size="64x48", seconds=2.0)
    try:
        env.reset(options={"episode": 3})
        unwrapped = env.unwrapped
        spec = unwrapped.follow_spec
        assert spec.world == WorldSpec(world)
        built = spec.world_of(3)
        assert unwrapped.world.world == built  # the same room, obstacles, start and pilots, drawn again
        assert built.relocates == (world == "empty")
        assert len(built.layout.distractors) == WORLDS[world].distractors
        assert len(built.layout.obstacles) == WORLDS[world].obstacles
    finally:
        env.close()
