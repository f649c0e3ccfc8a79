"""Training the learned follower on a continuous dataset: pose, velocity, visibility and class heads.

The loop is the paper trainer's ``fit`` (the same optimizer, schedule, seeded order, mirror,
run folder and resume); this module gives its recipe: the tasks, their validation, the
choice of the best epoch and what the checkpoint says of itself.
Validation is on whole held-out episodes; the best checkpoint is the one with the lowest
validation loss of all heads together (training loss without validation episodes).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch

from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.inference import predict
from deeptrack_cli.model.network import (
    CLASS_LOGITS,
    FREE_RANGE,
    POSE,
    VELOCITY,
    VISIBLE_LOGIT,
    DeepTrackNet,
    ModelConfig,
)
from deeptrack_cli.train.follower_tasks import FreeRangeTask, PoseTask, VelocityTask, VisibleTask
from deeptrack_cli.train.hints import validation_hints
from deeptrack_cli.train.pairs import EpisodePairs
from deeptrack_cli.train.task import ClassTask, Task
from deeptrack_cli.train.trainer import DatasetInfo, Recipe, TrainResult, fit

NEEDED_HEADS = (POSE, VELOCITY, VISIBLE_LOGIT)


def follower_tasks(config: TrainConfig, heads: tuple[str, ...], classes: np.ndarray) -> list[Task]:
    tasks: list[Task] = [PoseTask(config.pose_weight), VelocityTask(config.velocity_weight),
                         VisibleTask(config.visible_weight)]
    if CLASS_LOGITS in heads:
        tasks.append(ClassTask(classes, config.label_softness, config.class_weight))
    if FREE_RANGE in heads:
        tasks.append(FreeRangeTask(config.free_range_weight))
    return tasks


def _check_heads(config: TrainConfig, model_config: ModelConfig) -> None:
    missing = [head for head in NEEDED_HEADS if head not in model_config.heads]
    if missing or not model_config.own_velocity_input:
        raise UserInputError(f"preset {config.preset!r} has no follower heads; a continuous dataset trains "
                             "the follower: use --preset follower")


def _lowest_loss(history: list[dict]) -> bool:
    key = "val_loss" if not math.isnan(history[-1]["val_loss"]) else "train_loss"
    return history[-1][key] == min(row[key] for row in history)


def fit_follower(config: TrainConfig, train: EpisodePairs, val: EpisodePairs | None, dataset: DatasetInfo,
                 folder: Path, resume: bool = False, on_progress=None) -> TrainResult:
    return fit(config, train, val, dataset, folder, resume, on_progress, FOLLOWER)


def follower_outputs(model: DeepTrackNet, pairs: EpisodePairs, runtime, chunk: int = 1024) -> dict[str, np.ndarray]:
    """Every head's output for every pair, gathered ``chunk`` pairs at a time (frames are stored once);
    a network with a target hint is given the held-out hints (train/hints.py)."""
    hints = validation_hints(pairs.pose) if model.config.target_hint else None
    parts = [predict(model, pairs.frames[pairs.first[s:s + chunk]], pairs.frames[pairs.second[s:s + chunk]],
                     runtime, own_velocity=pairs.own_velocity[s:s + chunk],
                     hint=None if hints is None else hints[s:s + chunk]) for s in range(0, len(pairs), chunk)]
    return {name: np.concatenate([part[name] for part in parts]) for name in parts[0]}


def validate_follower(model, pairs: EpisodePairs | None, runtime, tasks: list[Task]) -> dict[str, float]:
    """Every head's held-out figures and the weighted loss of all of them."""
    names = ("val_loss", "val_distance_mae_m", "val_bearing_mae_deg", "val_heading_mae_deg", "val_v_rmse",
             "val_w_rmse", "val_visible_accuracy", "val_accuracy", "val_free_range_mae_m", "val_free_range_near_mae_m")
    if pairs is None or len(pairs) == 0:
        return dict.fromkeys(names, math.nan)
    outputs = follower_outputs(model, pairs, runtime)
    truth = {"pose": pairs.pose, "velocity": pairs.velocity, "visible": pairs.visible,
             "visible_first": pairs.visible_first, "free_range": pairs.free_range}
    row: dict[str, float] = {}
    tensors = {name: torch.from_numpy(value) for name, value in outputs.items()}
    batch = pairs.batch(np.arange(len(pairs)), images=False)
    loss = 0.0
    for task in tasks:
        loss += float(task.loss(tensors, task.targets(batch, torch.device("cpu"))))
        figures = task.evaluate(outputs, pairs.label if isinstance(task, ClassTask) else truth)
        row.update(figures)
    row["val_loss"] = loss
    return {name: row.get(name, math.nan) for name in names}


FOLLOWER = Recipe(
    tasks=lambda config, model_config, classes: follower_tasks(config, model_config.heads, classes),
    validate=validate_follower, is_best=_lowest_loss, check=_check_heads,
    empty="no training pairs: the chosen training episodes are empty or shorter than --gap-ticks",
    extra=lambda config: {"kind": "follower", "gap_ticks": config.gap_ticks}, accuracy=False)
