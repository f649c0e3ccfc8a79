"""Training one Deep-Track model: SGD, cross-entropy, the paper's decreasing learning rate."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.data.classes import nearest_class
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.network import DeepTrackNet
from deeptrack_cli.model.presets import preset_config
from deeptrack_cli.train.checkpoint import load_checkpoint, save_checkpoint
from deeptrack_cli.train.device import Runtime, pick_runtime, to_input
from deeptrack_cli.train.metrics import accuracy, confusion_matrix
from deeptrack_cli.train.pairs import PairSet
from deeptrack_cli.train.predict import predict
from deeptrack_cli.train.run_folder import WEIGHTS, write_results

Progress = Callable[..., None]  # (done, total, **info)


@dataclass
class DatasetInfo:
    path: str
    fingerprint: str
    classes: np.ndarray  # (K, 2)
    collect_config: dict  # how the data was made: the closed loop rebuilds the same scene from it


@dataclass
class TrainResult:
    folder: Path
    history: list[dict]
    runtime: str
    model: DeepTrackNet  # the network after the last epoch

    @property
    def final(self) -> dict:
        return self.history[-1]


def lr_factor(step: int, total: int, start: float, end: float) -> float:
    """Log-linear decay from ``start`` to ``end`` over ``total`` steps (a multiplier of start)."""
    return (end / start) ** (min(step, total - 1) / max(total - 1, 1))


def make_optimizer(model: nn.Module, config: TrainConfig) -> torch.optim.Optimizer:
    if config.optimizer == "adamw":
        return torch.optim.AdamW(model.parameters(), lr=config.lr_start, weight_decay=config.weight_decay)
    return torch.optim.SGD(model.parameters(), lr=config.lr_start, momentum=config.momentum,
                           weight_decay=config.weight_decay)


def fit(config: TrainConfig, train_pairs: PairSet, val_pairs: PairSet | None, dataset: DatasetInfo,
        folder: Path, resume: bool = False, on_progress: Progress | None = None) -> TrainResult:
    """Train on ``train_pairs``, validate on ``val_pairs`` after each epoch, write the run folder."""
    if len(train_pairs) == 0:
        raise UserInputError("no training pairs: the chosen training positions are empty")
    runtime = pick_runtime(config.precision, config.threads)
    torch.manual_seed(config.seed)
    model_config = preset_config(config.preset, len(dataset.classes))
    if train_pairs.input_size != model_config.input_size:
        raise ValueError(f"pairs are {train_pairs.input_size} px, preset needs {model_config.input_size}")
    model = DeepTrackNet(model_config).to(runtime.device, memory_format=torch.channels_last)
    optimizer = make_optimizer(model, config)
    steps_per_epoch = math.ceil(len(train_pairs) / config.batch_size)
    total_steps = config.iterations or config.epochs * steps_per_epoch
    epochs = math.ceil(total_steps / steps_per_epoch)
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda s: lr_factor(s, total_steps, config.lr_start, config.lr_end))
    history: list[dict] = []
    (folder / WEIGHTS).mkdir(exist_ok=True)
    last, best = folder / WEIGHTS / "last.pt", folder / WEIGHTS / "best.pt"
    extra = {"preset": config.preset, "classes": torch.as_tensor(dataset.classes, dtype=torch.float64),
             "train_config": config.to_dict(), "dataset_fingerprint": dataset.fingerprint,
             "collect_config": dataset.collect_config}
    if resume and last.is_file():
        state = load_checkpoint(last)
        if state.get("train_config") != config.to_dict():
            raise UserInputError(f"{last} was trained with another config; resume with the same options")
        model.load_state_dict(state["state_dict"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        history = list(state["history"])
    mirror_label = nearest_class(dataset.classes, train_pairs.velocity * np.array([1.0, -1.0]))
    targets = TrainTargets(dataset.classes, config.label_softness)
    loss_fn = nn.CrossEntropyLoss()
    step = len(history) * steps_per_epoch
    for epoch in range(len(history), epochs):
        started = time.monotonic()
        train_loss, train_acc, step = _train_epoch(
            model, optimizer, scheduler, loss_fn, train_pairs, mirror_label, targets, config, runtime, epoch, step,
            total_steps, on_progress)
        row = {"epoch": epoch + 1, "train_loss": train_loss, "train_accuracy": train_acc}
        row.update(_validate(model, val_pairs, runtime, len(dataset.classes)))
        seconds = time.monotonic() - started
        row.update({"lr": optimizer.param_groups[0]["lr"], "seconds": round(seconds, 2),
                    "pairs_per_second": round(len(train_pairs) / seconds, 1)})
        history.append(row)
        write_results(folder, history)
        state = {**extra, "epoch": epoch + 1, "history": history, "optimizer": optimizer.state_dict(),
                 "scheduler": scheduler.state_dict()}
        save_checkpoint(last, model, **state)
        if _is_best(history):
            save_checkpoint(best, model, **{**extra, "epoch": epoch + 1, "history": history})
        if step >= total_steps:
            break
    return TrainResult(folder, history, runtime.describe(), model)


def train_step(model: DeepTrackNet, optimizer: torch.optim.Optimizer, loss_fn: nn.Module, image1: np.ndarray,
               image2: np.ndarray, target: torch.Tensor, runtime: Runtime) -> tuple[torch.Tensor, torch.Tensor]:
    """One optimizer step on a batch of NHWC uint8 pairs: autocast forward, fp32 loss, backward."""
    with runtime.autocast():
        logits = model(to_input(image1, runtime), to_input(image2, runtime))
    loss = loss_fn(logits.float(), target)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return loss, logits


class TrainTargets:
    """What the loss compares the logits with: class indices, or soft labels from the velocity.

    Soft labels weigh each class by exp(-d^2 / 2s^2), d the distance of the commanded velocity
    to the class in (v, w): a pair near a class border is told so, instead of being pushed
    all the way to one side of a border it barely crossed. Their argmax is the paper's label.
    """

    def __init__(self, classes: np.ndarray, softness: float):
        self.classes = np.asarray(classes, dtype=np.float64)
        self.softness = softness

    def make(self, labels: np.ndarray, velocity: np.ndarray) -> torch.Tensor:
        if self.softness == 0:
            return torch.from_numpy(labels)
        distance2 = ((velocity[:, None, :] - self.classes[None]) ** 2).sum(axis=2)
        logit = -distance2 / (2 * self.softness**2)
        weights = np.exp(logit - logit.max(axis=1, keepdims=True))
        return torch.from_numpy((weights / weights.sum(axis=1, keepdims=True)).astype(np.float32))


def _train_epoch(model, optimizer, scheduler, loss_fn, pairs: PairSet, mirror_label: np.ndarray,
                 targets: TrainTargets, config: TrainConfig, runtime: Runtime, epoch: int, step: int, total_steps: int,
                 on_progress: Progress | None) -> tuple[float, float, int]:
    """One pass in a seeded order: a resumed run repeats an uninterrupted one epoch for epoch."""
    rng = np.random.default_rng([config.seed, epoch])
    torch.manual_seed(config.seed * 100_003 + epoch)
    order = rng.permutation(len(pairs))
    flips = rng.random(len(pairs)) < 0.5 if config.mirror else np.zeros(len(pairs), bool)
    model.train()
    loss_sum = correct = seen = 0
    started = time.monotonic()
    for start in range(0, len(order), config.batch_size):
        if step >= total_steps:
            break
        idx = order[start:start + config.batch_size]
        image1, image2 = pairs.image1[idx], pairs.image2[idx]
        labels = pairs.label[idx].copy()
        velocity = pairs.velocity[idx].copy()
        flip = flips[idx]
        if flip.any():
            image1[flip], image2[flip] = image1[flip, :, ::-1], image2[flip, :, ::-1]
            labels[flip] = mirror_label[idx][flip]
            velocity[flip, 1] *= -1.0
        target = torch.from_numpy(labels).to(runtime.device)
        loss, logits = train_step(model, optimizer, loss_fn, image1, image2,
                                  targets.make(labels, velocity).to(runtime.device), runtime)
        scheduler.step()
        step += 1
        loss_sum += float(loss.detach()) * len(idx)
        correct += int((logits.argmax(1) == target).sum())
        seen += len(idx)
        if on_progress:
            rate = seen / max(time.monotonic() - started, 1e-9)
            on_progress(step, total_steps, epoch=epoch + 1, loss=loss_sum / seen, rate=rate)
    return loss_sum / max(seen, 1), correct / max(seen, 1), step


def _validate(model, pairs: PairSet | None, runtime: Runtime, classes: int) -> dict:
    if pairs is None or len(pairs) == 0:
        return {"val_loss": float("nan"), "val_accuracy": float("nan")}
    probs = predict(model, pairs, runtime)
    loss = float(-np.log(np.clip(probs[np.arange(len(pairs)), pairs.label], 1e-12, None)).mean())
    matrix = confusion_matrix(pairs.label, probs.argmax(1), classes)
    return {"val_loss": loss, "val_accuracy": accuracy(matrix)}


def _is_best(history: list[dict]) -> bool:
    """Best by validation accuracy, or by training loss when there is no validation set."""
    key = "val_accuracy" if not math.isnan(history[-1]["val_accuracy"]) else "train_loss"
    values = [row[key] for row in history]
    return values[-1] == (max(values) if key == "val_accuracy" else min(values))
