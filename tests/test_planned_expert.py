"""The expert's pipeline (truth perception -> tracker -> planner) in the closed loop, and what it is given."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import deeptrack_cli  # noqa: F401
from deeptrack_cli.envs.rollout import rollout
from deeptrack_cli.policies import make_policy
from deeptrack_cli.policies.base import policy_context

SHORT = dict(image_size="80x60", seconds=12.0)


def run(world: str, policy_name: str, seed: int, episode: int):
    env = gym.make("deeptrack/Follow-v0", world=world, **SHORT)
    policy = make_policy(policy_name, policy_context(env.unwrapped.follow_spec, None))
    record = rollout(env, policy, seed=seed, episode=episode)
    env.close()
    return record, policy


@pytest.mark.parametrize("world", ["single", "distracted", "ambiguous"])
def test_the_expert_keeps_short_episodes_in_every_drawn_world(world):
    for episode in range(2):
        record, policy = run(world, "expert", 7, episode)
        assert record.lost_reason is None, f"{world} episode {episode} lost: {record.lost_reason}"
        assert policy.tracker.target is not None and policy.tracker.target.last_identity == 0  # never misled


def test_the_planner_policies_drive_the_law_in_the_empty_world_as_the_expert_does():
    records = [run("empty", name, 3, 0)[0] for name in ("expert", "planner-oracle", "planner-target-only")]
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


@pytest.mark.parametrize("option, words", [
    (["--planner", "nosuch=1"], "'nosuch' is not a setting"),
    (["--planner", "first_turns=0"], "first_turns 0 is outside 1..41"),
    (["--planner", "view_weight"], "is not KEY=VALUE"),
    (["--tracker", "high_score=2"], "high_score = 2.0 is outside"),
    (["--tracker", "gate=abc"], "is not a number"),
])
def test_a_planner_or_tracker_setting_out_of_range_is_one_line_and_writes_nothing(option, words, tmp_path):
    from typer.testing import CliRunner

    from deeptrack_cli.cli.main import app

    out = tmp_path / "run"
    result = CliRunner().invoke(app, ["track", "--mode", "continuous", "--world", "single", "--policies",
                                      "expert", "--episodes", "1", "--seconds", "2", "--out", str(out),
                                      *option])
    assert result.exit_code == 2
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error:") and words in lines[0]
    assert not out.exists()


def test_the_run_s_settings_reach_the_planner_and_the_tracker():
    env = gym.make("deeptrack/Follow-v0", world="single", **SHORT)
    context = policy_context(env.unwrapped.follow_spec, planner="first_turns=3,view_weight=5",
                             tracker="gate=9.21")
    policy = make_policy("expert", context)
    record = rollout(env, policy, seed=7, episode=0)
    assert policy.config.first_turns == 3 and policy.config.view_weight == 5.0
    assert len(np.unique(policy.planner.sequences[:, 0, 1])) == 3
    assert policy.tracker.config.gate == pytest.approx(9.21) and policy.tracker.config.confirm_hits == 1
    assert len(record.time) > 1
    env.close()


def test_a_target_box_outside_the_frame_is_refused_at_reset():
    env = gym.make("deeptrack/Follow-v0", world="single", **SHORT)
    context = policy_context(env.unwrapped.follow_spec, None).replace(target_box=(70.0, 10.0, 20.0, 10.0))
    policy = make_policy("expert", context)
    with pytest.raises(ValueError, match="outside the frame"):
        policy.reset()
    env.close()
