"""`deeptrack evaluate` on a continuous dataset: the follower's heads on every pair of its episodes.

Pose errors (distance, bearing, heading), velocity RMSE, visibility and class accuracy,
plus a plot of each head's answer against the truth.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deeptrack_cli.data.episodes.layout import EPISODES_GROUP, episodes_fingerprint
from deeptrack_cli.data.episodes.reader import open_episodes
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_json
from deeptrack_cli.model.checkpoint import check_classes, checkpoint_classes, load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.network import POSE, POSE_SCALE, VELOCITY, VELOCITY_SCALE
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.train.episode_pairs import load_episode_pairs
from deeptrack_cli.train.follower import follower_outputs, follower_tasks, validate_follower
from deeptrack_cli.train.session import resolve_groups
from deeptrack_cli.viz.scatter import plot_follower_scatter


@dataclass
class FollowerEvaluation:
    figures: dict[str, float]
    pairs: int
    episodes: list[str]
    fingerprint: str

    def to_dict(self) -> dict:
        return {"pairs": self.pairs, "episodes": self.episodes, "dataset_fingerprint": self.fingerprint,
                **{k.removeprefix("val_"): v for k, v in self.figures.items()}}


def evaluate_follower(model_path: str, data: str, episodes: tuple[str, ...] = (), json_path: str | None = None,
                      scatter: str | None = None) -> FollowerEvaluation:
    checkpoint = load_checkpoint(model_path)
    if checkpoint.get("kind") != "follower":
        raise UserInputError(f"{model_path} is not a follower checkpoint; a continuous dataset evaluates a follower")
    model = model_from_checkpoint(checkpoint)
    with open_episodes(data) as handle:
        classes = np.asarray(handle.attrs["classes"])
        check_classes(checkpoint_classes(checkpoint), classes, model_path, data)
        names, _ = resolve_groups(sorted(handle[EPISODES_GROUP]), episodes, (), "episode", 4)
        pairs = load_episode_pairs(handle, names, model.config.input_size, int(checkpoint["gap_ticks"]), classes,
                                   rows=model.config.input_rows)
        fingerprint = episodes_fingerprint(handle)
    runtime = pick_runtime()
    model = model.to(runtime.device)
    tasks = follower_tasks(_weights(checkpoint), model.config.heads, classes)
    figures = validate_follower(model, pairs, runtime, tasks)
    result = FollowerEvaluation(figures, len(pairs), names, fingerprint)
    if json_path:
        write_json(json_path, result.to_dict())
    if scatter:
        outputs = follower_outputs(model, pairs, runtime)
        keep = pairs.visible & pairs.visible_first
        plot_follower_scatter(pairs.pose[keep], outputs[POSE][keep] * np.asarray(POSE_SCALE), pairs.velocity[keep],
                              outputs[VELOCITY][keep] * np.asarray(VELOCITY_SCALE), Path(scatter))
    return result


def _weights(checkpoint: dict):
    from deeptrack_cli.configs.loader import config_from_dict
    from deeptrack_cli.configs.train import TrainConfig

    return config_from_dict(TrainConfig, dict(checkpoint["train_config"]), "train_config")
