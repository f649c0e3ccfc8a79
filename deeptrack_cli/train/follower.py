"""Training the learned follower on a continuous dataset: pose, velocity, visibility and class heads.

The loop is the paper trainer's (the same optimizer, schedule, seeded order, mirror, run
folder and resume); what differs is the data (pairs formed from episodes) and the tasks.
Validation is on whole held-out episodes; the best checkpoint is the one with the lowest
validation loss of all heads together (training loss without validation episodes).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import torch

from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.checkpoint import load_checkpoint, save_checkpoint
from deeptrack_cli.model.inference import predict
from deeptrack_cli.model.network import CLASS_LOGITS, POSE, VELOCITY, VISIBLE_LOGIT, DeepTrackNet, ModelConfig
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.presets import preset_config
from deeptrack_cli.runs import WEIGHTS, write_results
from deeptrack_cli.train.episode_pairs import EpisodePairs
from deeptrack_cli.train.follower_tasks import PoseTask, VelocityTask, VisibleTask
from deeptrack_cli.train.task import ClassTask, Task, mirror_batch
from deeptrack_cli.train.trainer import (
    DatasetInfo,
    TrainResult,
    batch_starts,
    lr_factor,
    make_optimizer,
    resume_from,
    train_step,
)

NEEDED_HEADS = (POSE, VELOCITY, VISIBLE_LOGIT)


def follower_tasks(config: TrainConfig, heads: tuple[str, ...], classes: np.ndarray) -> list[Task]:
    tasks: list[Task] = [PoseTask(config.pose_weight), VelocityTask(config.velocity_weight),
                         VisibleTask(config.visible_weight)]
    if CLASS_LOGITS in heads:
        tasks.append(ClassTask(classes, config.label_softness, config.class_weight))
    return tasks


def fit_follower(config: TrainConfig, train: EpisodePairs, val: EpisodePairs | None, dataset: DatasetInfo,
                 folder: Path, resume: bool = False, on_progress=None) -> TrainResult:
    if len(train) == 0:
        raise UserInputError("no training pairs: the chosen training episodes are empty or shorter than --gap-ticks")
    config = config.resolved()
    runtime = pick_runtime(config.precision, config.threads)
    torch.manual_seed(config.seed)
    model_config = preset_config(config.preset, len(dataset.classes))
    missing = [head for head in NEEDED_HEADS if head not in model_config.heads]
    if missing or not model_config.own_velocity_input:
        raise UserInputError(f"preset {config.preset!r} has no follower heads; a continuous dataset trains "
                             "the follower: use --preset follower")
    model = DeepTrackNet(model_config)
    if config.init:
        start = load_checkpoint(config.init)
        if ModelConfig.from_dict(dict(start.get("model_config", {}))) != model_config:
            raise UserInputError(f"--init {config.init} is another network than preset {config.preset!r}; "
                                 "start from a checkpoint of the same preset")
        model.load_state_dict(start["state_dict"])
    model = model.to(runtime.device, memory_format=torch.channels_last)
    optimizer = make_optimizer(model, config)
    steps_per_epoch = len(batch_starts(len(train), config.batch_size))
    total_steps = config.iterations or config.epochs * steps_per_epoch
    epochs = math.ceil(total_steps / steps_per_epoch)
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda s: lr_factor(s, total_steps, config.lr_start, config.lr_end))
    (folder / WEIGHTS).mkdir(exist_ok=True)
    last, best = folder / WEIGHTS / "last.pt", folder / WEIGHTS / "best.pt"
    extra = {"preset": config.preset, "classes": torch.as_tensor(dataset.classes, dtype=torch.float64),
             "train_config": config.to_dict(), "dataset_fingerprint": dataset.fingerprint,
             "collect_config": dataset.collect_config, "kind": "follower", "gap_ticks": config.gap_ticks}
    history = resume_from(last, config, model, optimizer, scheduler) if resume and last.is_file() else []
    tasks = follower_tasks(config, model_config.heads, dataset.classes)
    step = len(history) * steps_per_epoch
    for epoch in range(len(history), epochs):
        started = time.monotonic()
        train_loss, step = _epoch(model, optimizer, scheduler, tasks, train, config, runtime, epoch, step,
                                  total_steps, on_progress)
        row = {"epoch": epoch + 1, "train_loss": train_loss, **validate_follower(model, val, runtime, tasks)}
        seconds = time.monotonic() - started
        row.update({"lr": optimizer.param_groups[0]["lr"], "seconds": round(seconds, 2),
                    "pairs_per_second": round(len(train) / seconds, 1)})
        history.append(row)
        write_results(folder, history)
        save_checkpoint(last, model, **{**extra, "epoch": epoch + 1, "history": history,
                                        "optimizer": optimizer.state_dict(), "scheduler": scheduler.state_dict()})
        key = "val_loss" if not math.isnan(row["val_loss"]) else "train_loss"
        if row[key] == min(r[key] for r in history):
            save_checkpoint(best, model, **{**extra, "epoch": epoch + 1, "history": history})
        if step >= total_steps:
            break
    return TrainResult(folder, history, runtime.describe(), model)


def _epoch(model, optimizer, scheduler, tasks, pairs: EpisodePairs, config: TrainConfig, runtime, epoch: int,
           step: int, total_steps: int, on_progress) -> tuple[float, int]:
    rng = np.random.default_rng([config.seed, epoch])
    torch.manual_seed(config.seed * 100_003 + epoch)
    order = rng.permutation(len(pairs))
    flips = rng.random(len(pairs)) < 0.5 if config.mirror else np.zeros(len(pairs), bool)
    model.train()
    loss_sum = seen = 0.0
    started = time.monotonic()
    starts = batch_starts(len(order), config.batch_size)
    for start, end in zip(starts, [*starts[1:], len(order)], strict=True):
        if step >= total_steps:
            break
        idx = order[start:end]
        batch = mirror_batch(pairs.batch(idx), flips[idx], tasks)
        loss, _ = train_step(model, optimizer, tasks, batch, runtime)
        scheduler.step()
        step += 1
        loss_sum += float(loss.detach()) * len(idx)
        seen += len(idx)
        if on_progress:
            on_progress(step, total_steps, epoch=epoch + 1, loss=loss_sum / seen,
                        rate=seen / max(time.monotonic() - started, 1e-9))
    return loss_sum / max(seen, 1), step


def follower_outputs(model: DeepTrackNet, pairs: EpisodePairs, runtime, chunk: int = 1024) -> dict[str, np.ndarray]:
    """Every head's output for every pair, gathered ``chunk`` pairs at a time (frames are stored once)."""
    parts = [predict(model, pairs.frames[pairs.first[s:s + chunk]], pairs.frames[pairs.second[s:s + chunk]],
                     runtime, own_velocity=pairs.own_velocity[s:s + chunk]) for s in range(0, len(pairs), chunk)]
    return {name: np.concatenate([part[name] for part in parts]) for name in parts[0]}


def validate_follower(model, pairs: EpisodePairs | None, runtime, tasks: list[Task]) -> dict[str, float]:
    """Every head's held-out figures and the weighted loss of all of them."""
    names = ("val_loss", "val_distance_mae_m", "val_bearing_mae_deg", "val_heading_mae_deg", "val_v_rmse",
             "val_w_rmse", "val_visible_accuracy", "val_accuracy")
    if pairs is None or len(pairs) == 0:
        return dict.fromkeys(names, math.nan)
    outputs = follower_outputs(model, pairs, runtime)
    truth = {"pose": pairs.pose, "velocity": pairs.velocity, "visible": pairs.visible,
             "visible_first": pairs.visible_first}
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
