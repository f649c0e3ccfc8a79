"""Training the robot detector on continuous recordings' robot labels (`deeptrack train --preset detector`).

The heatmap learns CenterNet's penalty-reduced focal loss; the box, place, heading (and, with two
frames, motion) heads an L1 loss at each robot's centre cell; the free-floor head an L1 loss
where the recording keeps the true scan. The run folder is a training's like any other:
config.json (the configs, the recordings and their fingerprints, provenance), results.csv,
weights/last.pt (resumed from) and best.pt (the lowest held-out loss, or training loss without
held-out episodes), curves.png. Frames are taken in a seeded order, each mirrored or not by a
seeded draw, so a resumed run repeats an uninterrupted one epoch for epoch.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from deeptrack_cli.configs.detector import (
    FREE_FLOOR,
    HEADING,
    HEATMAP,
    MOTION,
    OFFSET,
    PLACE,
    SIZE,
    DetectorConfig,
)
from deeptrack_cli.configs.pipeline import PIPELINE_KEY, pipeline_settings
from deeptrack_cli.configs.presets import detector_config
from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.data.robot_labels import ROBOT_COLUMNS
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.detector import RobotDetector, answer, decode, frames_input
from deeptrack_cli.model.detector_checkpoint import detector_config_of, load_detector_payload, save_detector
from deeptrack_cli.model.runtime import Runtime, pick_runtime
from deeptrack_cli.perception.record import TRUTH
from deeptrack_cli.perception.scores import LEAST_PIXELS, detection_figures, pixels_at
from deeptrack_cli.runs import WEIGHTS, changed_settings, open_run_folder, write_config, write_results
from deeptrack_cli.streams import EPOCH, stream, torch_seed
from deeptrack_cli.tracking.identities import sightings_of_rows
from deeptrack_cli.train.detector_data import (
    DetectionFrames,
    DetectionTargets,
    batch_images,
    batch_targets,
    check_frame_size,
    check_recordings,
    data_files,
    load_frames,
    recording_records,
)
from deeptrack_cli.train.trainer import RUN_ONLY_FIELDS, batch_starts, lr_factor, make_optimizer

# each head's weight in the loss (CenterNet's: the box's size 0.1, the offset 1)
LOSS_WEIGHTS = {HEATMAP: 1.0, OFFSET: 1.0, SIZE: 0.1, PLACE: 1.0, HEADING: 0.5, MOTION: 0.5, FREE_FLOOR: 1.0}
VALIDATION_SCORE = 0.3  # the operating score the epoch's held-out recall and false positives are read at
EVALUATION_CHUNK = 256  # frames answered at once when validating


@dataclass
class DetectorTrainResult:
    folder: Path
    history: list[dict]
    runtime: str
    model: RobotDetector

    @property
    def final(self) -> dict:
        return self.history[-1]


def focal_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """CenterNet's heatmap loss: a focal loss whose negatives near a centre weigh (1 - target)^4 as much."""
    p = torch.sigmoid(logits.float()).clamp(1e-4, 1 - 1e-4)
    positive = target >= 1.0
    pos = -(torch.log(p) * (1 - p) ** 2)[positive].sum()
    neg = -(torch.log(1 - p) * p**2 * (1 - target) ** 4)[~positive].sum()
    return (pos + neg) / positive.sum().clamp(min=1)


def detector_loss(outputs: dict[str, torch.Tensor], targets: DetectionTargets) -> tuple[torch.Tensor, dict]:
    """The weighted loss of every head and each head's part."""
    parts = {HEATMAP: focal_loss(outputs[HEATMAP], torch.from_numpy(targets.heatmap))}
    b, r, c = (torch.from_numpy(targets.where[:, k]) for k in range(3))
    for name in (OFFSET, SIZE, PLACE, HEADING, MOTION):
        if name not in outputs:
            continue
        answered = outputs[name].float()[b, :, r, c]  # (P, 2)
        wanted = torch.from_numpy(getattr(targets, name))  # DetectionTargets names its fields as the outputs
        parts[name] = torch.nn.functional.l1_loss(answered, wanted) if len(wanted) else answered.sum() * 0.0
    floor = torch.from_numpy(targets.free_floor)
    known = torch.isfinite(floor)
    answered = outputs[FREE_FLOOR].float()
    parts[FREE_FLOOR] = ((answered - floor.nan_to_num())[known].abs().mean() if known.any()
                         else answered.sum() * 0.0)
    total = sum(LOSS_WEIGHTS[name] * value for name, value in parts.items())
    return total, {name: float(value.detach()) for name, value in parts.items()}


def validate_detector(model: RobotDetector, data: DetectionFrames, indices: np.ndarray,
                      runtime: Runtime) -> dict[str, float]:
    """The held-out loss, average precision, recall and false positives a frame (nan without held-out frames)."""
    names = ("val_loss", "val_ap50", "val_recall", "val_false_per_frame")
    if not len(indices):
        return dict.fromkeys(names, math.nan)
    model.eval()
    config = model.config
    loss, frames = 0.0, []
    for start in range(0, len(indices), EVALUATION_CHUNK):
        chunk = indices[start:start + EVALUATION_CHUNK]
        flips = np.zeros(len(chunk), bool)
        outputs = answer(model, batch_images(data, chunk, flips, config.frames), runtime)
        total, _ = detector_loss({k: torch.from_numpy(v) for k, v in outputs.items()},
                                 batch_targets(data, chunk, flips, config))
        loss += float(total) * len(chunk)
        found = decode(outputs, config, threshold=0.05)
        frames += [(found[k], sightings_of_rows(data.robots(n), TRUTH, ROBOT_COLUMNS), data.world_of(n))
                   for k, n in enumerate(chunk)]
    figures = detection_figures(frames, VALIDATION_SCORE, pixels_at(LEAST_PIXELS, config.width, config.height))
    return {"val_loss": loss / len(indices), "val_ap50": figures.average_precision, "val_recall": figures.recall,
            "val_false_per_frame": figures.false_per_frame}


def train_step(model, optimizer, data: DetectionFrames, indices: np.ndarray, flips: np.ndarray,
               runtime: Runtime) -> tuple[float, dict]:
    config = model.config
    images = batch_images(data, indices, flips, config.frames)
    targets = batch_targets(data, indices, flips, config)
    frames = frames_input(images)
    with runtime.autocast():
        outputs = model(frames.to(runtime.device).contiguous(memory_format=torch.channels_last))
    loss, parts = detector_loss(outputs, targets)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
    return float(loss.detach()), parts


def _epoch(model, optimizer, scheduler, data, train_idx, config: TrainConfig, runtime, epoch, step, total_steps,
           on_progress) -> tuple[float, int]:
    rng = stream(config.seed, epoch, EPOCH)
    order = train_idx[rng.permutation(len(train_idx))]
    flips = rng.random(len(order)) < 0.5 if config.mirror else np.zeros(len(order), bool)
    torch.manual_seed(torch_seed(config.seed, epoch))
    model.train()
    loss_sum, seen, started = 0.0, 0, time.monotonic()
    starts = batch_starts(len(order), config.batch_size)  # a last batch of one frame joins the one before
    for start, end in zip(starts, [*starts[1:], len(order)], strict=True):
        if step >= total_steps:
            break
        batch = slice(start, end)
        loss, _ = train_step(model, optimizer, data, order[batch], flips[batch], runtime)
        scheduler.step()
        step += 1
        loss_sum += loss * len(order[batch])
        seen += len(order[batch])
        if on_progress:
            on_progress(step, total_steps, epoch=epoch + 1, loss=loss_sum / seen,
                        rate=seen / max(time.monotonic() - started, 1e-9))
    return loss_sum / max(seen, 1), step


def _is_best(history: list[dict]) -> bool:
    key = "val_loss" if not math.isnan(history[-1]["val_loss"]) else "train_loss"
    return history[-1][key] == min(row[key] for row in history)


def fit_detector(config: TrainConfig, network: DetectorConfig, data: DetectionFrames, train_idx: np.ndarray,
                 val_idx: np.ndarray, folder: Path, extra: dict, resume: bool = False,
                 on_progress: Callable | None = None) -> DetectorTrainResult:
    """Train on frames ``train_idx``, validate on ``val_idx`` after each epoch, write the run folder."""
    runtime = pick_runtime(config.precision, config.threads)
    torch.manual_seed(config.seed)
    model = RobotDetector(network)
    if config.init:
        model.load_state_dict(_start_payload(config, network)["state_dict"])
    model = model.to(runtime.device, memory_format=torch.channels_last)
    optimizer = make_optimizer(model, config)
    steps_per_epoch = len(batch_starts(len(train_idx), config.batch_size))
    total_steps = config.iterations or config.epochs * steps_per_epoch
    epochs = math.ceil(total_steps / steps_per_epoch)
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda s: lr_factor(s, total_steps, config.lr_start, config.lr_end, config.lr_shape))
    (folder / WEIGHTS).mkdir(exist_ok=True)
    last = folder / WEIGHTS / "last.pt"
    history: list[dict] = []
    if resume and last.is_file():
        state = check_detector_resume(last, config, network, extra["recordings"])
        model.load_state_dict(state["state_dict"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        history = list(state["history"])
    step = len(history) * steps_per_epoch
    for epoch in range(len(history), epochs):
        started = time.monotonic()
        train_loss, step = _epoch(model, optimizer, scheduler, data, train_idx, config, runtime, epoch, step,
                                  total_steps, on_progress)
        row = {"epoch": epoch + 1, "train_loss": train_loss, **validate_detector(model, data, val_idx, runtime)}
        seconds = time.monotonic() - started
        row.update({"lr": optimizer.param_groups[0]["lr"], "seconds": round(seconds, 2),
                    "frames_per_second": round(len(train_idx) / seconds, 1)})
        history.append(row)
        _save_epoch(folder, model, history, extra, optimizer, scheduler)
        if step >= total_steps:
            break
    return DetectorTrainResult(folder, history, runtime.describe(), model)


def _save_epoch(folder: Path, model: RobotDetector, history: list[dict], extra: dict, optimizer, scheduler) -> None:
    write_results(folder, history)
    state = {**extra, "epoch": history[-1]["epoch"], "history": history, PIPELINE_KEY: pipeline_settings()}
    save_detector(folder / WEIGHTS / "last.pt", model, **state, optimizer=optimizer.state_dict(),
                  scheduler=scheduler.state_dict())
    if _is_best(history):
        save_detector(folder / WEIGHTS / "best.pt", model, **state)


def _start_payload(config: TrainConfig, network: DetectorConfig) -> dict:
    """``--init``: a detector checkpoint of the same network."""
    payload = load_detector_payload(config.init)
    if detector_config_of(payload) != network:
        raise UserInputError(f"--init {config.init} is another detector than preset {config.preset!r} builds for "
                             "these recordings; start from a detector of the same preset and frame size")
    return payload


def check_detector_resume(last: Path, config: TrainConfig, network: DetectorConfig, recordings: list[dict]) -> dict:
    """``last``'s checkpoint when the run may continue from it: the same settings, recordings and network."""
    state = load_detector_payload(last)
    changed = changed_settings(state.get("train_config") or {}, config.to_dict(), RUN_ONLY_FIELDS)
    if [r["fingerprint"] for r in state.get("recordings", [])] != [r["fingerprint"] for r in recordings]:
        changed.append("the recordings")
    if detector_config_of(state) != network:
        changed.append("the network")
    if changed:
        raise UserInputError(f"{last} was trained with other settings ({', '.join(changed)}); resume with the same "
                             "ones, or remove the run folder or choose another --out to train afresh")
    if "optimizer" not in state or "scheduler" not in state or not isinstance(state.get("history"), list):
        raise UserInputError(f"{last} holds no training state to resume from; remove the run folder to train afresh")
    return state


def detector_network(config: TrainConfig, camera: tuple[int, int, float]) -> DetectorConfig:
    width, height, hfov = camera
    return dataclasses.replace(detector_config(config.preset), width=width, height=height, hfov_deg=hfov)


def train_detector(config: TrainConfig, resume: bool = False, on_decode: Callable | None = None,
                   on_progress: Callable | None = None) -> DetectorTrainResult:
    """The whole `train --preset detector` command as a library call; every check before any write."""
    config = config.resolved()
    paths = data_files(config.data)
    camera = check_recordings(paths)
    network = detector_network(config, camera)
    check_frame_size(network, camera, ", ".join(map(str, paths)))
    if config.init:
        _start_payload(config, network)
    last = Path(config.out) / WEIGHTS / "last.pt"
    if resume and last.is_file():
        check_detector_resume(last, config, network, recording_records(paths))
    folder = open_run_folder(config.out, resume)
    data = load_frames(paths, on_decode)
    held_out = data.select(config.val_positions) if config.val_positions else np.zeros(len(data), bool)
    chosen = data.select(config.train_positions) if config.train_positions else ~held_out
    train_idx = np.flatnonzero(chosen & ~held_out)[::config.frame_step]
    val_idx = np.flatnonzero(held_out)[::config.frame_step]
    if not len(train_idx):
        raise UserInputError("no training frames: every episode is held out; name fewer with --val-positions")
    write_config(folder, {"train": config.to_dict(), "detector": network.to_dict(),
                          "dataset": {"kind": "detector", "recordings": data.files, "train_frames": len(train_idx),
                                      "val_frames": len(val_idx), "val_episodes": list(config.val_positions)}})
    extra = {"preset": config.preset, "train_config": config.to_dict(), "recordings": data.files}
    result = fit_detector(config, network, data, train_idx, val_idx, folder, extra, resume, on_progress)
    _plot(result.history, folder / "curves.png")
    return result


def _plot(history: list[dict], path: Path) -> None:
    # matplotlib: only once a training is done
    from deeptrack_cli.viz.curves import plot_detector_curves

    plot_detector_curves(history, path)


def train_summary(result: DetectorTrainResult) -> str:
    last = result.final
    held = ("" if math.isnan(last["val_loss"]) else
            f", held out: loss {last['val_loss']:.4f}, AP50 {last['val_ap50']:.3f}, recall {last['val_recall']:.3f}, "
            f"{last['val_false_per_frame']:.3f} false a frame")
    return (f"trained the detector {len(result.history)} epochs on {result.runtime}: train loss "
            f"{last['train_loss']:.4f}{held}")
