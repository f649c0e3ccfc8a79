"""The follow world as gymnasium environments: the checker, seeds, vectorised runs, the policy contract."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import deeptrack_cli  # noqa: F401  (registers the environments)
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.policies import check_policy_names, known_policies
from deeptrack_cli.track.registration import FOLLOW_ID, STOP_AND_GO_ID

TINY = dict(image_size="64x48", seconds=3.0)


def follow_env(**options):
    return gym.make(FOLLOW_ID, **{**TINY, **options})


def run(env, seed: int, actions) -> tuple[list[np.ndarray], list[float], list[dict]]:
    observation, info = env.reset(seed=seed)
    frames, rewards, infos = [observation["image"]], [], [info]
    for action in actions:
        observation, reward, terminated, truncated, info = env.step(action)
        frames.append(observation["image"])
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            break
    return frames, rewards, infos


def test_gymnasiums_checker_passes_on_the_follow_world():
    env = follow_env(render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_gymnasiums_checker_passes_on_stop_and_go(tiny_dataset):
    env = gym.make(STOP_AND_GO_ID, data=str(tiny_dataset), steps=3, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    observation, _ = env.reset(seed=0)
    assert observation["image"].shape == (2, 48, 64, 3) and observation["image"].dtype == np.uint8
    env.close()


def test_observation_holds_the_sensors_and_info_the_truth():
    env = follow_env()
    observation, info = env.reset(seed=3)
    assert set(observation) == {"image", "own_velocity", "time"}
    assert observation["image"].shape == (48, 64, 3) and observation["image"].dtype == np.uint8
    np.testing.assert_array_equal(observation["own_velocity"], [0.0, 0.0])
    for key in ("distance_m", "bearing_rad", "relative_heading_rad", "target_velocity", "visible"):
        assert key in info
    assert 1.0 <= info["distance_m"] <= 3.0 and info["visible"]
    observation, reward, terminated, truncated, info = env.step(np.array([0.1, 0.0]))
    np.testing.assert_allclose(observation["own_velocity"], [0.1, 0.0])
    assert observation["time"][0] == pytest.approx(0.1) and -1.0 <= reward <= 1.0
    env.close()


def test_same_seed_and_actions_give_the_same_frames_and_rewards_another_seed_another_start():
    actions = [np.array([0.2, 0.1 * np.sin(k)]) for k in range(12)]
    env = follow_env()
    a, b = run(env, 5, actions), run(env, 5, actions)
    for left, right in zip(a[0], b[0], strict=True):
        np.testing.assert_array_equal(left, right)
    assert a[1] == b[1] and len(a[1]) == 12
    other = run(env, 6, actions)
    assert other[2][0]["distance_m"] != a[2][0]["distance_m"]
    env.close()


def test_reset_draws_the_episodes_that_track_draws():
    from deeptrack_cli.configs.track import TrackConfig
    from deeptrack_cli.envs.follow_spec import track_spec
    from deeptrack_cli.track.scene import scene_config

    config = TrackConfig(mode="continuous", seed=4, **TINY)
    spec = track_spec(config, scene_config(None, None, "continuous"))
    env = follow_env(seed=4)
    env.reset()  # episode 0 of the env's seed
    env.reset()  # the next one
    assert env.unwrapped.index == 1
    plan = spec.plan(1)
    assert env.unwrapped.plan.standoff == plan.standoff
    np.testing.assert_array_equal(env.unwrapped.plan.follower_start, plan.follower_start)
    env.reset(seed=4, options={"episode": 1})
    np.testing.assert_array_equal(env.unwrapped.plan.target_start, plan.target_start)
    env.close()


def test_the_episode_ends_truncated_at_its_time_and_refuses_another_step():
    env = follow_env(seconds=1.0, camera_hz=5, lost_seconds=0.5)
    env.reset(seed=0)
    ends = [env.step(np.zeros(2))[2:4] for _ in range(5)]
    assert ends[-1] == (False, True) and all(end == (False, False) for end in ends[:-1])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
    env.close()


def test_a_lost_target_terminates_with_its_reason():
    env = follow_env(seconds=20.0, lost_seconds=0.5, standoff=1.0, start_distance=(1.0, 1.0))
    env.reset(seed=0)
    for _ in range(200):
        _, reward, terminated, truncated, info = env.step(np.array([0.0, 1.0]))  # turn away on the spot
        if terminated:
            break
    assert terminated and not truncated and reward == 0.0
    assert info["lost_reason"] in ("out of view", "distance")
    env.close()


def test_render_draws_the_overlay_on_an_enlarged_view():
    env = follow_env(render_mode="rgb_array")
    observation, _ = env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48 * 8, 64 * 8, 3) and frame.dtype == np.uint8  # at least 480 px wide
    plain = np.repeat(np.repeat(observation["image"], 8, axis=0), 8, axis=1)
    assert np.any(frame != plain)  # text was drawn
    env.close()


@pytest.mark.parametrize(("options", "words"), [
    ({"camera_hz": 7}, ["--camera-hz 7", "does not divide"]),
    ({"seconds": 0.1}, ["--seconds"]),
    ({"scenario": "spiral"}, ["--scenario 'spiral'", "unknown"]),
    ({"policies": ("expert",)}, ["unknown keyword 'policies'"]),
])
def test_bad_keywords_get_the_commands_one_line_errors(options, words):
    with pytest.raises(UserInputError) as error:
        follow_env(**options)
    assert all(word in str(error.value) for word in words) and "\n" not in str(error.value)


def test_make_works_without_importing_the_package_first():
    code = ("import gymnasium as gym, sys; env = gym.make('deeptrack_cli:deeptrack/Follow-v0', image_size='64x48');"
            "obs, _ = env.reset(seed=0); sys.exit(0 if obs['image'].shape == (48, 64, 3) else 1)")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == 0


def test_it_runs_under_the_async_vector_env_one_scene_per_process():
    envs = gym.vector.AsyncVectorEnv([lambda: follow_env() for _ in range(2)])
    observations, infos = envs.reset(seed=[1, 2])
    assert observations["image"].shape == (2, 48, 64, 3)
    assert infos["distance_m"][0] != infos["distance_m"][1]
    for _ in range(3):
        observations, rewards, terminated, truncated, _ = envs.step(np.zeros((2, 2), dtype=np.float32))
    assert rewards.shape == (2,) and not terminated.any()
    envs.close()


def test_every_policy_names_its_modes_and_is_refused_in_the_other():
    assert {"expert", "follower", "visual-servo", "still", "model", "copy", "oracle"} <= set(known_policies())
    assert "expert" in known_policies("continuous") and "expert" not in known_policies("stop-and-go")
    assert {"oracle", "still", "visual-servo", "model", "copy"} <= set(known_policies("stop-and-go"))
    with pytest.raises(UserInputError, match="does not run in stop-and-go mode"):
        check_policy_names(["expert"], "stop-and-go")


def test_a_vision_policy_never_sees_the_truth():
    from deeptrack_cli.envs.rollout import rollout
    from deeptrack_cli.policies.base import Action, Policy, policy_context

    seen = []

    class Peeking(Policy):
        def act(self, observation, info):
            seen.append(dict(info))
            return Action(np.zeros(2))

    env = follow_env(seconds=1.0, lost_seconds=0.5)
    spec = env.unwrapped.follow_spec
    episode = rollout(env, Peeking(policy_context(spec, None)), seed=0)
    assert seen and all(info == {} for info in seen)
    assert len(episode.time) == 11 and episode.lost_reason is None
    env.close()
