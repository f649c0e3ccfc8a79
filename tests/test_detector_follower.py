"""The follower on the pipeline (a detector -> the tracker -> the planner on its own scan map) in the closed loop."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from typer.testing import CliRunner

import deeptrack_cli  # noqa: F401
from deeptrack_cli.cli.main import app
from deeptrack_cli.configs.detector import DetectorConfig
from deeptrack_cli.envs.rollout import rollout
from deeptrack_cli.model.detector import RobotDetector
from deeptrack_cli.model.detector_checkpoint import save_detector
from deeptrack_cli.policies import make_policy
from deeptrack_cli.policies.base import policy_context
from tests.test_collect_cli import assert_one_line_error
from tests.test_planned_expert import run

runner = CliRunner()


@pytest.mark.parametrize("world", ["single", "distracted", "ambiguous"])
def test_the_pipeline_follower_on_true_perception_keeps_short_episodes(world):
    """The tracker, the planner, the odometry and the scan map together, fed the truth's record: every part
    of the follower but the detector."""
    record, policy = run(world, "detector-follower-true-perception", 7, 0)
    assert record.lost_reason is None, f"{world}: lost ({record.lost_reason})"
    assert policy.tracker.target is not None and policy.tracker.target.last_identity == 0  # never misled
    assert len(policy.map.points) > 0  # it saw walls or obstacles and kept them


def test_the_detector_follower_drives_within_its_limits_on_any_detector(tmp_path):
    path = tmp_path / "detector.pt"
    save_detector(path, RobotDetector(DetectorConfig(width=80, height=64, channels=(8, 8, 16, 16),
                                                     head_channels=8)))
    env = gym.make("deeptrack/Follow-v0", world="single", image_size="80x64", seconds=3.0)
    context = policy_context(env.unwrapped.follow_spec, str(path))
    policy = make_policy("detector-follower", context)
    record = rollout(env, policy, seed=1, episode=0)
    env.close()
    commands = np.array(record.follower_command)
    assert len(commands) > 10 and np.isfinite(commands).all()
    assert (commands[:, 0] <= context.limits.v_max + 1e-9).all() and (np.abs(commands[:, 1]) <= context.limits.w_max
                                                                       + 1e-9).all()


def test_a_detector_of_another_frame_size_is_refused_in_one_line(tmp_path):
    path = tmp_path / "detector.pt"
    save_detector(path, RobotDetector(DetectorConfig(channels=(8, 8, 16, 16), head_channels=8)))  # 160x120
    result = runner.invoke(app, ["track", "--mode", "continuous", "--policies", "detector-follower", "--model",
                                 str(path), "--image-size", "80x64", "--episodes", "1", "--seconds", "3",
                                 "--out", str(tmp_path / "run")])
    assert_one_line_error(result, "reads 160x120 frames")
    assert not (tmp_path / "run").exists()


def test_a_pair_network_given_as_the_detector_follower_s_model_is_refused(tmp_path):
    from pathlib import Path

    network = Path(__file__).resolve().parent.parent / "models" / "follower.pt"
    result = runner.invoke(app, ["track", "--mode", "continuous", "--policies", "detector-follower", "--model",
                                 str(network), "--episodes", "1", "--seconds", "3", "--out", str(tmp_path / "run")])
    assert_one_line_error(result, "not a robot detector")
    assert not (tmp_path / "run").exists()


def test_the_network_follower_and_the_detector_follower_run_side_by_side(tmp_path):
    """--model for the pair network, --detector for the pipeline policies: one run, the same episodes."""
    import json
    from pathlib import Path

    models = Path(__file__).resolve().parent.parent / "models"
    result = runner.invoke(app, ["track", "--mode", "continuous", "--policies", "follower,detector-follower",
                                 "--model", str(models / "follower.pt"), "--detector", str(models / "detector.pt"),
                                 "--episodes", "1", "--seconds", "2", "--workers", "1",
                                 "--out", str(tmp_path / "run")])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "run" / "track.json").read_text())["summary"]
    assert set(summary) == {"follower", "detector-follower"}
    refused = runner.invoke(app, ["track", "--mode", "continuous", "--policies", "detector-follower",
                                  "--detector", str(models / "follower.pt"), "--episodes", "1", "--seconds", "2",
                                  "--out", str(tmp_path / "other")])
    assert_one_line_error(refused, "not a robot detector")
