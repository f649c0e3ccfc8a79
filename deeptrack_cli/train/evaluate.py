"""`deeptrack evaluate`: a checkpoint on a dataset's groups; figures, JSON and pictures.

On a stop-and-go dataset: accuracy, confusion matrix, per-class figures and velocity RMSE of the
paper's network, and the gallery of misclassified pairs. On a continuous dataset: the
follower's heads on every pair of its episodes (pose errors, velocity RMSE, visibility and
class accuracy), and a plot of each head's answer against the truth.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from deeptrack_cli.configs.loader import config_from_dict
from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_json
from deeptrack_cli.model.checkpoint import (
    check_classes,
    checkpoint_classes,
    load_checkpoint,
    model_from_checkpoint,
    models_from_checkpoint,
)
from deeptrack_cli.model.ensemble import average_answers
from deeptrack_cli.model.inference import answer_classes, answer_velocities, predict, with_mirror_average
from deeptrack_cli.model.network import POSE, POSE_SCALE, VELOCITY, VELOCITY_SCALE
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.train.follower import follower_outputs, follower_tasks, validate_follower
from deeptrack_cli.train.kinds.base import DatasetKind
from deeptrack_cli.train.metrics import accuracy, confusion_matrix, per_class
from deeptrack_cli.train.pairs import PairSet
from deeptrack_cli.viz.curves import plot_confusion
from deeptrack_cli.viz.gallery import pair_tile, save_rgb, tile_grid
from deeptrack_cli.viz.scatter import plot_follower_scatter, plot_velocity_scatter


@dataclass
class Evaluation:
    accuracy: float
    confusion: np.ndarray
    per_class: list[dict]
    predicted: np.ndarray
    truth: np.ndarray
    positions: list[str]
    classes: np.ndarray
    answered: np.ndarray  # (N, 2) the [v, w] answered: the velocity head's, or the predicted class's
    commanded: np.ndarray  # (N, 2) the [v, w] the target was sent

    @property
    def rmse(self) -> tuple[float, float]:
        """RMSE of the answered v (m/s) and w (rad/s) against the commanded ones."""
        if len(self.commanded) == 0:
            return float("nan"), float("nan")
        error = self.answered - self.commanded
        return float(np.sqrt((error[:, 0] ** 2).mean())), float(np.sqrt((error[:, 1] ** 2).mean()))

    def to_dict(self) -> dict:
        v_rmse, w_rmse = self.rmse
        return {"accuracy": self.accuracy, "v_rmse": v_rmse, "w_rmse": w_rmse, "pairs": int(len(self.truth)),
                "positions": self.positions, "classes": self.classes.tolist(), "confusion": self.confusion.tolist(),
                "per_class": self.per_class}


def score(truth: np.ndarray, predicted: np.ndarray, classes: np.ndarray, positions: list[str],
          answered: np.ndarray, commanded: np.ndarray) -> Evaluation:
    matrix = confusion_matrix(truth, predicted, len(classes))
    return Evaluation(accuracy(matrix), matrix, per_class(matrix), predicted, truth, positions, classes,
                      np.asarray(answered, dtype=np.float64), np.asarray(commanded, dtype=np.float64))


def misclassified_gallery(pairs: PairSet, predicted: np.ndarray, classes: np.ndarray, path: Path,
                          handle, limit: int = 24) -> int:
    """The paper's Figure 11: wrong pairs at full resolution, true and predicted velocity."""
    wrong = np.flatnonzero(predicted != pairs.label)[:limit]
    tiles = []
    for row in wrong:
        name, i = str(pairs.position[row]), int(pairs.index[row])
        group = handle["positions"][name]
        t, p = classes[pairs.label[row]], classes[predicted[row]]
        v, w = pairs.velocity[row]
        caption = (f"pos {name} #{i}  sent [{v:.2f}, {w:+.2f}]  true [{t[0]:.1f}, {t[1]:+.1f}]"
                   f"  predicted [{p[0]:.1f}, {p[1]:+.1f}]")
        tiles.append(pair_tile(group["image1"][i], group["image2"][i], caption))
    save_rgb(path, tile_grid(tiles, 2))
    return len(wrong)


def member_answers(kind: DatasetKind, handle, names: list[str], models: list, runtime, classes: np.ndarray,
                   test_mirror: bool) -> tuple[list[dict], list[dict] | None, PairSet]:
    """Each network's answers for the pairs of ``names``, decoded as that network sees them (its band,
    its window): single-view, and mirror-averaged where ``test_mirror`` (else None); and the pairs
    (their labels and velocities are the same whichever network's decoding)."""
    single, mirrored = [], []
    for model in models:
        pairs = kind.decode(handle, names, model.config, 0)
        model = model.to(runtime.device, memory_format=torch.channels_last)
        plain = predict(model, pairs.image1, pairs.image2, runtime)
        single.append(plain)
        if test_mirror:
            mirrored.append(with_mirror_average(model, plain, pairs.image1, pairs.image2, runtime, classes))
    return single, mirrored if test_mirror else None, pairs


def evaluate_pairs(kind: DatasetKind, model_path: str, data: str, positions: tuple[str, ...] = (),
                   out_json: str | None = None, gallery: str | None = None, confusion_png: str | None = None,
                   scatter: str | None = None, test_mirror: bool = False) -> Evaluation:
    """Run ``model_path`` on the stop-and-go dataset ``data`` (all positions unless given); write what is asked for."""
    checkpoint = load_checkpoint(model_path)
    if checkpoint.get("kind") == "follower":
        raise UserInputError(f"{model_path} is a follower checkpoint; a stop-and-go dataset evaluates a pair network: "
                             "evaluate the follower on a continuous dataset (`deeptrack collect --mode continuous`)")
    models = models_from_checkpoint(checkpoint)  # an ensemble's members each see the pairs their own way
    classes = checkpoint_classes(checkpoint)
    runtime = pick_runtime()
    with kind.open(data) as handle:
        check_classes(classes, np.asarray(handle.attrs["classes"]), model_path, data)
        names, _ = kind.resolve(handle, positions, ())
        single, mirrored, pairs = member_answers(kind, handle, names, models, runtime, classes, test_mirror)
        outputs = average_answers(mirrored or single)
        result = score(pairs.label, answer_classes(outputs, classes), classes, names,
                       answer_velocities(outputs, classes), pairs.velocity)
        if gallery:
            misclassified_gallery(pairs, result.predicted, classes, Path(gallery), handle)
        fingerprint = kind.fingerprint(handle)
    if scatter:
        plot_velocity_scatter(result.commanded, result.answered, Path(scatter))
    if confusion_png:
        plot_confusion(result.confusion, classes, Path(confusion_png), f"{Path(model_path).name} on {Path(data).name}")
    if out_json:
        payload = {**result.to_dict(), "model": str(model_path), "data": str(data), "dataset_fingerprint": fingerprint,
                   "trained_on_fingerprint": checkpoint.get("dataset_fingerprint")}
        write_json(out_json, payload)
    return result


@dataclass
class FollowerEvaluation:
    figures: dict[str, float]
    pairs: int
    episodes: list[str]
    fingerprint: str

    def to_dict(self) -> dict:
        return {"pairs": self.pairs, "episodes": self.episodes, "dataset_fingerprint": self.fingerprint,
                **{k.removeprefix("val_"): v for k, v in self.figures.items()}}


def evaluate_episodes(kind: DatasetKind, model_path: str, data: str, episodes: tuple[str, ...] = (),
                      json_path: str | None = None, scatter: str | None = None) -> FollowerEvaluation:
    """Run the follower ``model_path`` on every pair of the continuous dataset ``data`` (all episodes unless given)."""
    checkpoint = load_checkpoint(model_path)
    if checkpoint.get("kind") != "follower":
        raise UserInputError(f"{model_path} is not a follower checkpoint; a continuous dataset evaluates a follower")
    model = model_from_checkpoint(checkpoint)
    with kind.open(data) as handle:
        classes = np.asarray(handle.attrs["classes"])
        check_classes(checkpoint_classes(checkpoint), classes, model_path, data)
        names, _ = kind.resolve(handle, episodes, ())
        pairs = kind.decode(handle, names, model.config, int(checkpoint["gap_ticks"]))
        fingerprint = kind.fingerprint(handle)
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
    return config_from_dict(TrainConfig, dict(checkpoint["train_config"]), "train_config")
