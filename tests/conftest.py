"""Shared fixtures: tiny datasets made by the real collector (small images, few pairs)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch

from deeptrack_cli.configs.collect import CollectConfig, with_image_size
from deeptrack_cli.data.collect import collect

TINY_W, TINY_H = 64, 48
# the thread count the session's trained fixtures train with, whatever a test set before them: a thread
# count moves a trained network's last bits, and which test first asks for a fixture is not fixed when
# the suite runs in two workers (the pins were made from a fixture trained on one thread)
FIXTURE_THREADS = 1


def tiny_config(out: Path, **changes) -> CollectConfig:
    base = CollectConfig(positions=3, pairs=9, out=str(out), workers=1)
    config = dataclasses.replace(base, sim=with_image_size(base.sim, TINY_W, TINY_H))
    return dataclasses.replace(config, **changes)


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory) -> Path:
    """3 positions x 3 pairs at 64x48, collected once for the whole session."""
    out = tmp_path_factory.mktemp("tiny") / "tiny.h5"
    collect(tiny_config(out))
    return out


TWO_CLASSES = ((0.2, 0.0), (0.5, 0.0))


@pytest.fixture(scope="session")
def learnable_dataset(tmp_path_factory) -> Path:
    """4 positions x 12 pairs of two well-separated classes (slow and fast straight ahead).

    2 s steps: at the tiny test images a 4 s fast step takes the target too far to stay
    more than a few pixels wide.
    """
    out = tmp_path_factory.mktemp("learnable") / "two.h5"
    collect(tiny_config(out, positions=4, pairs=48, sampling="classes", classes=TWO_CLASSES, step_seconds=2.0))
    return out


@pytest.fixture(scope="session")
def tiny_episodes(tmp_path_factory) -> Path:
    """3 continuous episodes x 3 s at 64x48 and 10 Hz (31 frames each), recorded once."""
    from deeptrack_cli.configs.episodes import EpisodeSettings

    out = tmp_path_factory.mktemp("episodes") / "follow.h5"
    base = CollectConfig(out=str(out), workers=1, mode="continuous",
                         continuous=EpisodeSettings(episodes=3, seconds=3.0))
    collect(dataclasses.replace(base, sim=with_image_size(base.sim, TINY_W, TINY_H)))
    return out


@pytest.fixture(scope="session")
def tiny_follower(tiny_episodes, tmp_path_factory) -> Path:
    """A follower-tiny checkpoint trained 3 epochs on ``tiny_episodes`` (episode 2 held out)."""
    from deeptrack_cli.configs.train import TrainConfig
    from deeptrack_cli.train.session import train_model

    out = tmp_path_factory.mktemp("follower") / "run"
    before = torch.get_num_threads()
    torch.set_num_threads(FIXTURE_THREADS)
    try:
        train_model(TrainConfig(data=str(tiny_episodes), out=str(out), preset="follower-tiny", epochs=3,
                                val_positions=("2",), batch_size=8))
    finally:
        torch.set_num_threads(before)
    return out / "weights" / "best.pt"


def stop_and_go_spec_of(config):
    """The stop-and-go world `track` builds for ``config``."""
    from deeptrack_cli.envs.stop_and_go import stop_and_go_spec
    from deeptrack_cli.track.scene import scene_config

    return stop_and_go_spec(config, scene_config(config.data, config.model, config.mode))
