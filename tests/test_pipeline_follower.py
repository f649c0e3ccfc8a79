"""The Follower API on a robot detector: the pipeline (detector -> tracker -> planner) with frames in, (v, w) out."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import deeptrack_cli  # noqa: F401
from deeptrack_cli import Follower
from deeptrack_cli.detector_perception import DetectorPerceiver
from deeptrack_cli.tracking.config import TargetChoice

DETECTOR = Path(__file__).parents[1] / "models" / "detector.pt"


def follow_in_the_simulator(world: str, seconds: float, seed: int = 7, size: str = "160x120"):
    """The API driving the simulator's follower from its camera alone; the episode's record and the follower."""
    env = gym.make("deeptrack/Follow-v0", world=world, image_size=size, seconds=seconds)
    observation, _ = env.reset(seed=seed)
    task = env.unwrapped.task
    follower = Follower.load(DETECTOR, standoff=task["standoff"])  # the distance the episode asks to keep
    follower.reset(TargetChoice(box=task["target_box"]) if size == "160x120" else None)
    done = False
    while not done:
        command = follower.act(observation["image"], float(observation["time"][0]), observation["own_velocity"])
        observation, _, terminated, truncated, _ = env.step(np.array(command))
        done = terminated or truncated
    episode = env.unwrapped.episode
    env.close()
    return episode, follower


def test_a_detector_checkpoint_loads_as_the_pipeline_follower_and_keeps_the_target():
    episode, follower = follow_in_the_simulator("empty", 12.0)
    assert isinstance(follower.perceiver, DetectorPerceiver)
    assert episode.lost_reason is None, episode.lost_reason
    target = follower.tracker.target
    assert target is not None and target.confirmed and follower.last_answer.aim is not None
    distances = np.asarray(episode.distance)
    assert abs(np.median(distances[len(distances) // 2:]) - episode.standoff) < 0.5  # it keeps the standoff


def test_a_frame_of_another_size_is_read_at_the_detector_s():
    follower = Follower.load(DETECTOR)
    frame = np.full((240, 320, 3), 128, np.uint8)
    v, w = follower.act(frame, 0.0)
    assert np.isfinite([v, w]).all()


def state(follower: Follower):
    tracker = follower.tracker
    return (follower.last_time, len(tracker.all_tracks), tracker.odometry.pose.tolist(),
            follower.pipeline.map.points.tolist(), follower.pipeline.out_of_view)


@pytest.mark.parametrize("call, words", [
    (lambda f, frame: f.act(frame.astype(np.float32), 1.0), "uint8"),
    (lambda f, frame: f.act(frame[..., :2], 1.0), "RGB frame"),
    (lambda f, frame: f.act(frame, 0.1), "not after the previous"),
    (lambda f, frame: f.act(frame, float("nan")), "finite"),
    (lambda f, frame: f.act(frame, 1.0, own_velocity=(1.0,)), "two numbers"),
    (lambda f, frame: f.act(frame, 1.0, own_velocity=(1e9, 0.0)), "beyond"),
])
def test_bad_input_is_refused_and_changes_nothing(call, words):
    follower = Follower.load(DETECTOR)
    env = gym.make("deeptrack/Follow-v0", world="empty", image_size="160x120", seconds=3.0)
    observation, _ = env.reset(seed=3)
    frame = observation["image"]
    for k, t in enumerate((0.0, 0.1, 0.2)):
        follower.act(frame, t, (0.1 * k, 0.0))
    env.close()
    before, digest = state(follower), follower.state_digest()
    with pytest.raises(ValueError, match=words):
        call(follower, frame)
    assert state(follower) == before and follower.state_digest() == digest
    follower.act(frame, 0.3)  # it goes on as if the bad call never came


def test_a_new_episode_restarts_the_clock_and_a_target_box_outside_the_frame_is_refused():
    follower = Follower.load(DETECTOR)
    frame = np.zeros((120, 160, 3), np.uint8)
    follower.act(frame, 5.0)
    follower.reset()
    follower.act(frame, 0.0)
    with pytest.raises(ValueError, match="outside the frame"):
        follower.reset(TargetChoice(box=(150.0, 10.0, 20.0, 10.0)))
    with pytest.raises(ValueError, match="associate must be True or False"):
        Follower.load(DETECTOR, associate="no")
    assert Follower.load(DETECTOR, associate=False).pipeline.tracker_config.gate == float("inf")  # the ablation


def test_the_checkpoint_s_planner_and_tracker_settings_are_the_follower_s(tmp_path):
    import torch

    from deeptrack_cli.configs.pipeline import PIPELINE_KEY, pipeline_settings
    from deeptrack_cli.planning.config import DETECTOR_PLANNER
    from deeptrack_cli.tracking.config import DETECTOR_TRACKER

    assert Follower.load(DETECTOR).pipeline.planner.config == DETECTOR_PLANNER  # none kept: the defaults
    payload = torch.load(DETECTOR, weights_only=True)
    settings = pipeline_settings()
    settings["planner"]["bearing_weight"] = 3.5
    settings["tracker"]["gate"] = 20.0
    kept = tmp_path / "kept.pt"
    torch.save({**payload, PIPELINE_KEY: settings}, kept)
    follower = Follower.load(kept)
    assert follower.pipeline.planner.config.bearing_weight == 3.5
    assert follower.pipeline.tracker_config == DETECTOR_TRACKER.__class__(**settings["tracker"])
    settings["tracker"]["gate"] = -1.0
    torch.save({**payload, PIPELINE_KEY: settings}, kept)
    with pytest.raises(ValueError, match="stored tracker settings are refused"):
        Follower.load(kept)
