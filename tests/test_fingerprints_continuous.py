"""Continuous results pinned bit for bit: a continuous collection and every continuous policy's run.

Per numeric platform (tests/pins.py): the AVX2 pins were made before the follow world became a
gymnasium environment, the AVX-512 ones once the follower became the pipeline (its AVX2 pin went
with the follower it pinned). Moving code must not move a single byte or figure.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from deeptrack_cli.configs.collect import CollectConfig, with_image_size
from deeptrack_cli.configs.episodes import EpisodeSettings
from deeptrack_cli.configs.track import TrackConfig
from deeptrack_cli.data.collect import collect
from deeptrack_cli.data.episodes.layout import LABEL_DATASETS
from deeptrack_cli.track.modes.base import episode_path
from deeptrack_cli.track.modes.continuous import Continuous
from deeptrack_cli.track.session import track
from tests.pins import file_hash, pins

PIN_FILE = "continuous_fingerprints.json"
MODELS = Path(__file__).parents[1] / "models"
# the figures the pins were made with (wall-clock ones aside); figures added later are not pinned
PINNED_FIGURES = ("success", "time_tracked_s", "distance_error_m", "bearing_error_deg", "reward", "reward_per_step",
                  "collision", "invisible_frames", "lost_reason", "standoff_m", "relocations")


def run_hash(folder: Path, policies: tuple[str, ...], episodes: int) -> str:
    """Every stored tick of every episode and its figures (wall-clock ones aside)."""
    digest = hashlib.sha256()
    for name in policies:
        for k in range(episodes):
            finished = Continuous.load(episode_path(folder, name, k))
            episode, row = finished.episode, finished.row
            for field in dataclasses.fields(episode):
                value = getattr(episode, field.name)
                digest.update(field.name.encode())
                digest.update(np.ascontiguousarray(np.asarray(value, dtype=object if value is None else None))
                              .tobytes() if value is not None else b"None")
            figures = {key: row[key] for key in PINNED_FIGURES}
            digest.update(json.dumps(figures, sort_keys=True).encode())
    return digest.hexdigest()


def continuous_collection(out: Path) -> Path:
    base = CollectConfig(out=str(out), workers=1, mode="continuous",
                         continuous=EpisodeSettings(episodes=2, seconds=4.0))
    collect(dataclasses.replace(base, sim=with_image_size(base.sim, 64, 48)))
    return out


def follower_run(out: Path, policies: tuple[str, ...], model: str | None) -> Path:
    """Two workers: a run does not depend on their number (tests/test_continuous.py), and the model's
    scene renders at the checkpoint's camera size, most of this file's time."""
    config = TrackConfig(mode="continuous", policies=policies, model=model, episodes=2, seconds=6.0, workers=2,
                         out=str(out))
    return track(config).folder


RUNS = {
    "track_follower": (("follower", "expert", "visual-servo", "still"), "follower.pt"),
    "track_model": (("model", "pose-feedback", "copy"), "paper-cpu.pt"),
}


def test_a_continuous_collection_equals_the_pinned_one(tmp_path):
    recorded = continuous_collection(tmp_path / "follow.h5")
    # the robot labels came after the pin: everything the file held before is unchanged, bit for bit
    assert file_hash(recorded, "episodes", with_attrs=True, leave_out=LABEL_DATASETS) == \
        pins(PIN_FILE)["collect_continuous"]


@pytest.mark.parametrize("run", sorted(RUNS))
def test_a_continuous_run_equals_the_pinned_one(tmp_path, run):
    policies, model = RUNS[run]
    folder = follower_run(tmp_path / run, policies, str(MODELS / model))
    assert run_hash(folder, policies, 2) == pins(PIN_FILE)[run]
