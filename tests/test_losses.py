"""A run in a drawn world stores every distractor's path and draws each lost episode with its room."""

from __future__ import annotations

import numpy as np
from typer.testing import CliRunner

from deeptrack_cli.cli.main import app
from deeptrack_cli.envs.episode import WorldEpisode
from deeptrack_cli.track.modes.base import episode_path
from deeptrack_cli.track.modes.continuous import Continuous
from deeptrack_cli.track.modes.losses import loss_picture_path
from deeptrack_cli.viz.losses import world_poses


def track(out, world: str):
    result = CliRunner().invoke(app, ["track", "--mode", "continuous", "--world", world, "--policies", "still,expert",
                                      "--episodes", "1", "--seconds", "20", "--image-size", "64x48", "--workers", "1",
                                      "--out", str(out)])
    assert result.exit_code == 0, result.output
    return out


def test_a_lost_episode_in_a_drawn_world_is_drawn_and_its_distractors_are_kept(tmp_path):
    out = track(tmp_path / "run", "distracted")
    lost = Continuous.load(episode_path(out, "still", 0))
    episode, row = lost.episode, lost.row
    assert row["lost_reason"]  # standing still loses a moving target within seconds
    assert isinstance(episode, WorldEpisode)
    distractors = np.asarray(episode.distractors)
    assert distractors.shape == (len(episode.time), 2, 3)  # `distracted`: two distractors, every tick
    picture = loss_picture_path(out, "still", 0)
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    kept = Continuous.load(episode_path(out, "expert", 0)).episode
    assert kept.lost_reason is None and not loss_picture_path(out, "expert", 0).exists()


def test_the_empty_world_draws_no_losses(tmp_path):
    out = track(tmp_path / "run", "empty")
    lost = Continuous.load(episode_path(out, "still", 0))
    episode, row = lost.episode, lost.row
    assert row["lost_reason"] and not isinstance(episode, WorldEpisode)
    assert not (out / "losses").exists()


def test_world_poses_put_a_robot_seen_ahead_in_front_of_the_follower():
    follower = np.array([[1.0, 2.0, np.pi / 2]])
    places = world_poses(follower, np.array([[[1.0, 0.5, 0.0]]]))  # 1 m ahead, 0.5 m to the left
    assert np.allclose(places[0, 0], [0.5, 3.0])
