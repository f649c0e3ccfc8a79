"""Training one Deep-Track model: SGD, cross-entropy, the paper's decreasing learning rate."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.domain.classes import nearest_class
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.checkpoint import is_ensemble, load_checkpoint, save_checkpoint
from deeptrack_cli.model.inference import (
    answer_classes,
    answer_velocities,
    hint_input,
    own_velocity_input,
    predict,
    velocity_answer,
)
from deeptrack_cli.model.network import CLASS_LOGITS, VELOCITY, DeepTrackNet, ModelConfig
from deeptrack_cli.model.runtime import Runtime, pick_runtime, to_input
from deeptrack_cli.runs import WEIGHTS, changed_settings, write_results
from deeptrack_cli.streams import EPOCH, HINTS, stream, torch_seed
from deeptrack_cli.train import distributed
from deeptrack_cli.train.follower_tasks import VelocityTask
from deeptrack_cli.train.hints import simulated_hints
from deeptrack_cli.train.kinds.base import DatasetInfo
from deeptrack_cli.train.pairs import PairSet
from deeptrack_cli.train.task import Batch, ClassTask, Task, mirror_batch

Progress = Callable[..., None]  # (done, total, **info)


@dataclass
class TrainResult:
    folder: Path
    history: list[dict]
    runtime: str
    model: DeepTrackNet  # the network after the last epoch

    @property
    def final(self) -> dict:
        return self.history[-1]


def lr_factor(step: int, total: int, start: float, end: float, shape: str = "log-linear") -> float:
    """The rate at ``step`` of ``total`` as a multiplier of ``start``, from 1 down to ``end / start``.

    'log-linear' multiplies by the same factor every step; 'cosine' follows half a cosine wave
    from start to end, so the rate stays near ``start`` longer and falls at the end.
    """
    done = min(step, total - 1) / max(total - 1, 1)
    if shape == "cosine":
        return (end + (start - end) * 0.5 * (1.0 + math.cos(math.pi * done))) / start
    return (end / start) ** done


def make_optimizer(model: nn.Module, config: TrainConfig) -> torch.optim.Optimizer:
    if config.optimizer == "adamw":
        return torch.optim.AdamW(model.parameters(), lr=config.lr_start, weight_decay=config.weight_decay)
    return torch.optim.SGD(model.parameters(), lr=config.lr_start, momentum=config.momentum,
                           weight_decay=config.weight_decay)


@dataclass(frozen=True)
class Recipe:
    """What one kind of training differs in; the loop in ``fit`` is the same for all.

    The paper's network trains its class head with a running accuracy and keeps the epoch of
    the best held-out accuracy; the follower (train/follower.py) trains four heads and keeps
    the epoch of the lowest held-out loss.
    """

    tasks: Callable[[TrainConfig, ModelConfig, np.ndarray], list[Task]]
    validate: Callable[..., dict]  # (model, pairs or None, runtime, tasks) -> the epoch's held-out figures
    is_best: Callable[[list[dict]], bool]  # is the last epoch of the history the best so far
    empty: str = "no training pairs: the chosen training positions are empty"
    check: Callable[[TrainConfig, ModelConfig], None] = lambda config, model: None  # refuse a wrong preset
    extra: Callable[[TrainConfig], dict] = lambda config: {}  # what the checkpoints carry besides
    accuracy: bool = True  # the first task's running accuracy is the epoch's train_accuracy


def fit(config: TrainConfig, train_pairs, val_pairs, dataset: DatasetInfo, folder: Path, resume: bool = False,
        on_progress: Progress | None = None, recipe: Recipe | None = None) -> TrainResult:
    """Train on ``train_pairs``, validate on ``val_pairs`` after each epoch, write the run folder.

    The pairs are a PairSet (the paper's dataset) or EpisodePairs (a continuous one): both give
    a ``Batch`` for a set of indices.
    """
    recipe = recipe or PAPER
    if len(train_pairs) == 0:
        raise UserInputError(recipe.empty)
    config = config.resolved()
    runtime = pick_runtime(config.precision, distributed.threads_per_rank(config.threads))
    torch.manual_seed(config.seed)
    model_config = with_camera(config.network_config(len(dataset.classes), train_pairs.kind), dataset)
    recipe.check(config, model_config)
    wanted = model_config.view
    if train_pairs.view != wanted:
        raise ValueError(f"pairs are decoded as (size, rows, window) {train_pairs.view}, "
                         f"the network takes {wanted}")
    model = DeepTrackNet(model_config)
    if config.init:
        _start_from(config, model_config, model)
    model = model.to(runtime.device, memory_format=torch.channels_last)
    trained = distributed.wrap(model)  # under torchrun: the gradients averaged over the ranks at every step
    optimizer = make_optimizer(model, config)
    entries = epoch_entries(train_pairs, config.crowded_repeats)  # every pair, the crowded ones repeated
    steps_per_epoch = len(batch_starts(distributed.rank_count(len(entries)), distributed.rank_batch(config.batch_size)))
    total_steps = config.iterations or config.epochs * steps_per_epoch
    epochs = math.ceil(total_steps / steps_per_epoch)
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda s: lr_factor(s, total_steps, config.lr_start, config.lr_end, config.lr_shape))
    main = distributed.is_main()  # the one process that writes (rank 0 under torchrun)
    if main:
        (folder / WEIGHTS).mkdir(exist_ok=True)
    last = folder / WEIGHTS / "last.pt"
    extra = {"preset": config.preset, "classes": torch.as_tensor(dataset.classes, dtype=torch.float64),
             "train_config": config.to_dict(), "dataset_fingerprint": dataset.fingerprint,
             "collect_config": dataset.collect_config, **recipe.extra(config)}
    history = (resume_from(last, config, model, optimizer, scheduler, dataset.fingerprint)
               if resume and last.is_file() else [])
    tasks = recipe.tasks(config, model_config, dataset.classes)
    step = len(history) * steps_per_epoch
    for epoch in range(len(history), epochs):
        started = time.monotonic()
        train_loss, train_acc, step = _train_epoch(
            trained, optimizer, scheduler, tasks, train_pairs, entries, config, runtime, epoch, step, total_steps,
            on_progress, recipe.accuracy, model_config.target_hint, model_config.window_coords)
        row = {"epoch": epoch + 1, "train_loss": train_loss}
        if recipe.accuracy:
            row["train_accuracy"] = train_acc
        if main:  # the held-out figures: rank 0's, the others go on to the next epoch
            row.update(recipe.validate(model, val_pairs, runtime, tasks))
        seconds = time.monotonic() - started
        row.update({"lr": optimizer.param_groups[0]["lr"], "seconds": round(seconds, 2),
                    "pairs_per_second": round(len(entries) / seconds, 1)})
        history.append(row)
        if main:
            _save_epoch(folder, model, recipe, history, extra, optimizer, scheduler)
        if step >= total_steps:
            break
    return TrainResult(folder, history, runtime.describe(), model)


def _save_epoch(folder: Path, model: DeepTrackNet, recipe: Recipe, history: list[dict], extra: dict, optimizer,
                scheduler) -> None:
    """results.csv, weights/last.pt (to resume from) and weights/best.pt when this epoch is the best."""
    write_results(folder, history)
    epoch = history[-1]["epoch"]
    state = {**extra, "epoch": epoch, "history": history, "optimizer": optimizer.state_dict(),
             "scheduler": scheduler.state_dict()}
    save_checkpoint(folder / WEIGHTS / "last.pt", model, **state)
    if recipe.is_best(history):
        save_checkpoint(folder / WEIGHTS / "best.pt", model, **{**extra, "epoch": epoch, "history": history})


def with_camera(model_config: ModelConfig, dataset: DatasetInfo) -> ModelConfig:
    """A hinted network puts the hint's bearing on the column the dataset's camera saw it at."""
    camera = (dataset.collect_config or {}).get("sim", {}).get("camera") or {}
    if not model_config.target_hint or "hfov_deg" not in camera:
        return model_config
    return dataclasses.replace(model_config, hint_hfov_deg=float(camera["hfov_deg"]))


def _start_from(config: TrainConfig, model_config: ModelConfig, model: DeepTrackNet) -> None:
    """``--init``: the weights of a checkpoint of the same network (fine-tuning, DAgger rounds).

    The network may add heads to the checkpoint's (a follower given a free-range head): those
    start fresh, every other weight is the checkpoint's. A network with a target hint may start
    from one without: the hint's weights start at zero, so it answers as the checkpoint did."""
    start = load_checkpoint(config.init)
    if is_ensemble(start):
        raise UserInputError(f"--init {config.init} holds {len(start['members'])} networks averaged; start from "
                             "one of the checkpoints it was made of")
    start_config = ModelConfig.from_dict(dict(start.get("model_config", {})))
    if model_config.target_hint and not start_config.target_hint:
        start["state_dict"] = with_hint_weights(start["state_dict"], model)
        start_config = dataclasses.replace(start_config, target_hint=True, hint_hfov_deg=model_config.hint_hfov_deg)
    added = [head for head in model_config.heads if head not in start_config.heads]
    kept = [head for head in model_config.heads if head in start_config.heads]
    if (dataclasses.replace(start_config, heads=model_config.heads) != model_config
            or kept != list(start_config.heads)):
        raise UserInputError(f"--init {config.init} is another network than preset {config.preset!r}; "
                             "start from a checkpoint of the same preset")
    missing, unexpected = model.load_state_dict(start["state_dict"], strict=False)
    fresh = {key for key in missing if any(key.startswith(DeepTrackNet.head_prefix(head)) for head in added)}
    if unexpected or set(missing) != fresh:
        raise UserInputError(f"--init {config.init} does not hold this network's weights; "
                             "start from a checkpoint of the same preset")


def with_hint_weights(state: dict[str, torch.Tensor], model: DeepTrackNet) -> dict[str, torch.Tensor]:
    """An unhinted network's weights for ``model``'s layers that take the hint: zeros for the
    hint's input channel and FC inputs (the first conv of each branch and the hidden layer)."""
    state = dict(state)
    wanted = model.state_dict()
    for name in HINTED_WEIGHTS:
        have = state.get(name)
        if have is None or name not in wanted:
            continue
        grown = wanted[name]
        if have.shape[0] != grown.shape[0] or have.shape[2:] != grown.shape[2:] or have.shape[1] >= grown.shape[1]:
            continue  # another network: the config check after this refuses it
        grown = torch.zeros_like(grown)
        grown[:, :have.shape[1]] = have  # the hint's inputs come last
        state[name] = grown
    return state


HINTED_WEIGHTS = ("branch1.0.weight", "branch2.0.weight", "hidden.1.weight")  # the layers that take the hint


# options that change how a training runs or where its files lie, not what it learns
RUN_ONLY_FIELDS = ("threads", "out", "data")


def check_start(config: TrainConfig, dataset: DatasetInfo, kind: str, resume: bool = False,
                recipe: Recipe | None = None) -> None:
    """What ``fit`` would refuse at its start, checked before the run folder or its config.json is written:
    the preset against the data (the recipe's check), ``--init``'s checkpoint, and a ``--resume``'s settings
    against the ones weights/last.pt was trained with. A refused command so leaves the folder as it was."""
    recipe = recipe or PAPER
    config = config.resolved(kind)
    model_config = with_camera(config.network_config(len(dataset.classes), kind), dataset)
    recipe.check(config, model_config)
    if config.init:
        _start_from(config, model_config, DeepTrackNet(model_config))
    last = Path(config.out) / WEIGHTS / "last.pt"
    if resume and last.is_file():
        check_resume(last, config, model_config, dataset.fingerprint)


def check_resume(last: Path, config: TrainConfig, model_config: ModelConfig, fingerprint: str | None = None) -> dict:
    """``last``'s checkpoint when the run may continue from it: every option but the run-only ones must match,
    the dataset (moved or not) must be the one it started on, and the network the one ``config`` builds."""
    state = load_checkpoint(last)
    changed = changed_settings(state.get("train_config") or {}, config.to_dict(), RUN_ONLY_FIELDS)
    if fingerprint is not None and state.get("dataset_fingerprint") not in (None, fingerprint):
        changed.append("the dataset")
    if changed:
        raise UserInputError(f"{last} was trained with other settings ({', '.join(changed)}); resume with "
                             "the same ones, or remove the run folder or choose another --out to train afresh")
    if ModelConfig.from_dict(dict(state.get("model_config", {}))) != model_config:
        raise UserInputError(f"{last} is another network than preset {config.preset!r} builds now; "
                             "remove the run folder or choose another --out to train afresh")
    return state


def resume_from(last: Path, config: TrainConfig, model: nn.Module, optimizer, scheduler,
                fingerprint: str | None = None) -> list[dict]:
    """Load ``last``'s weights, optimizer and schedule into the run; its history so far.

    Only the same training continues (``check_resume``).
    """
    state = check_resume(last, config, model.config, fingerprint)
    model.load_state_dict(state["state_dict"])
    optimizer.load_state_dict(state["optimizer"])
    scheduler.load_state_dict(state["scheduler"])
    return list(state["history"])


def batch_starts(count: int, batch_size: int) -> list[int]:
    """Where each batch of an epoch starts; a last batch of one pair joins the one before it.

    Batch norm cannot train on a single pair, and dropping it would leave a pair unseen.
    """
    starts = list(range(0, count, batch_size))
    if len(starts) > 1 and count - starts[-1] == 1:
        starts.pop()
    return starts


def make_tasks(config: TrainConfig, model_config: ModelConfig, classes: np.ndarray) -> list[Task]:
    """The heads a stop-and-go dataset trains: the paper's class head, the velocity regression, or both."""
    tasks: list[Task] = []
    if CLASS_LOGITS in model_config.heads:
        tasks.append(ClassTask(classes, config.label_softness))
    if VELOCITY in model_config.heads:
        tasks.append(VelocityTask(config.velocity_weight, classes))
    return tasks


def _check_pair_heads(config: TrainConfig, model_config: ModelConfig) -> None:
    other = [name for name in model_config.heads if name not in (CLASS_LOGITS, VELOCITY)]
    if other or model_config.own_velocity_input:
        raise UserInputError(f"a stop-and-go dataset trains the class and velocity heads only (preset "
                             f"{config.preset!r}, "
                             f"heads {', '.join(model_config.heads)}); use --heads class, velocity or class,velocity")


def train_step(model: DeepTrackNet, optimizer: torch.optim.Optimizer, tasks: list[Task], batch: Batch,
               runtime: Runtime) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """One optimizer step on a batch of NHWC uint8 pairs: autocast forward, fp32 loss, backward."""
    targets = [task.targets(batch, runtime.device) for task in tasks]
    own = None if batch.own_velocity is None else own_velocity_input(batch.own_velocity, runtime)
    hint = hint_input(batch.hint, runtime)
    with runtime.autocast():
        outputs = model(to_input(batch.image1, runtime), to_input(batch.image2, runtime), own, hint)
    loss = sum(task.loss(outputs, target) for task, target in zip(tasks, targets, strict=True))
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return loss, outputs


def epoch_entries(pairs, crowded_repeats: int = 1) -> np.ndarray:
    """The pairs an epoch takes, by index: every pair once, and each crowded one (another robot
    beside the target in view: ``EpisodePairs.crowded``) ``crowded_repeats`` times in all."""
    everyone = np.arange(len(pairs))
    crowded = getattr(pairs, "crowded", None)
    if crowded_repeats <= 1 or crowded is None or not crowded.any():
        return everyone
    return np.concatenate([everyone, np.repeat(np.flatnonzero(crowded), crowded_repeats - 1)])


def _train_epoch(model, optimizer, scheduler, tasks: list[Task], pairs, entries: np.ndarray, config: TrainConfig,
                 runtime: Runtime, epoch: int, step: int, total_steps: int,
                 on_progress: Progress | None, accuracy: bool = True,
                 hinted: bool = False, coords: bool = False) -> tuple[float, float, int]:
    """One pass in a seeded order: a resumed run repeats an uninterrupted one epoch for epoch.

    Under torchrun each rank takes its shard of the same order at its share of the batch.
    ``entries``: the pair indices the epoch takes (``epoch_entries``). ``hinted``: every batch
    gets target hints drawn from the truth (train/hints.py), seeded too. ``coords``: the images
    carry the window's frame coordinates, which the mirror flips (model/window.py).
    """
    rng = stream(config.seed, epoch, EPOCH)
    hints = stream(config.seed, epoch, HINTS, distributed.rank()) if hinted else None
    torch.manual_seed(torch_seed(config.seed, epoch, distributed.rank()))
    order = rng.permutation(len(entries))
    flips = rng.random(len(entries)) < 0.5 if config.mirror else np.zeros(len(entries), bool)
    order = distributed.shard(order)
    model.train()
    loss_sum = correct = seen = 0
    started = time.monotonic()
    starts = batch_starts(len(order), distributed.rank_batch(config.batch_size))
    for start, end in zip(starts, [*starts[1:], len(order)], strict=True):
        if step >= total_steps:
            break
        taken = order[start:end]
        idx = entries[taken]
        batch = pairs.batch(idx)
        if hints is not None:  # where the target is expected, drawn before the mirror flips it
            batch.hint = simulated_hints(batch.pose, hints)
        batch = mirror_batch(batch, flips[taken], tasks, coords)
        loss, outputs = train_step(model, optimizer, tasks, batch, runtime)
        scheduler.step()
        step += 1
        loss_sum += float(loss.detach()) * len(idx)
        if accuracy:
            correct += tasks[0].correct(outputs, batch)
        seen += len(idx)
        if on_progress:
            rate = seen / max(time.monotonic() - started, 1e-9)
            on_progress(step, total_steps, epoch=epoch + 1, loss=loss_sum / seen, rate=rate)
    loss_sum, correct, seen = distributed.sum_over_ranks(loss_sum, correct, seen)
    return loss_sum / max(seen, 1), correct / max(seen, 1), step


PAIR_FIGURES = ("val_loss", "val_accuracy", "val_v_rmse", "val_w_rmse")


def validate(model, pairs: PairSet | None, runtime: Runtime, tasks: list[Task]) -> dict:
    if pairs is None or len(pairs) == 0:
        return dict.fromkeys(PAIR_FIGURES, float("nan"))
    outputs = predict(model, pairs.image1, pairs.image2, runtime)
    return pair_figures(outputs, pairs.label, pairs.velocity, tasks)


def pair_figures(outputs: dict[str, np.ndarray], label: np.ndarray, velocity: np.ndarray,
                 tasks: list[Task]) -> dict[str, float]:
    """Held-out loss, accuracy of the network's class, RMSE of its answered [v, w] against the command.

    A network with both heads answers its class head's class and its velocity head's [v, w];
    ``val_nearest_accuracy`` is then the accuracy of the class nearest that [v, w].
    """
    classes = tasks[0].classes
    loss = 0.0
    for task in tasks:
        if isinstance(task, ClassTask):
            loss += task.evaluate(outputs, label)["val_loss"]
        else:
            no_images = np.zeros((len(label), 0), np.uint8)  # the targets only, as EpisodePairs.batch(images=False)
            targets = task.targets(Batch(no_images, no_images, label, velocity), torch.device("cpu"))
            loss += float(task.loss({name: torch.from_numpy(value) for name, value in outputs.items()}, targets))
    error = answer_velocities(outputs, classes) - velocity
    row = {"val_loss": loss, "val_accuracy": float((answer_classes(outputs, classes) == label).mean()),
           "val_v_rmse": float(np.sqrt((error[:, 0] ** 2).mean())),
           "val_w_rmse": float(np.sqrt((error[:, 1] ** 2).mean()))}
    if CLASS_LOGITS in outputs and VELOCITY in outputs:
        row["val_nearest_accuracy"] = float((nearest_class(classes, velocity_answer(outputs)) == label).mean())
    return row


def _is_best(history: list[dict]) -> bool:
    """Best by validation accuracy, or by training loss when there is no validation set."""
    key = "val_accuracy" if not math.isnan(history[-1]["val_accuracy"]) else "train_loss"
    values = [row[key] for row in history]
    return values[-1] == (max(values) if key == "val_accuracy" else min(values))


# the module's functions are looked up when called, so tests can script them
PAPER = Recipe(tasks=lambda config, model_config, classes: make_tasks(config, model_config, classes),
               validate=lambda *args: validate(*args), is_best=lambda history: _is_best(history),
               check=lambda config, model_config: _check_pair_heads(config, model_config))
