"""`deeptrack evaluate`: a checkpoint on a dataset's positions; figures, JSON, failure gallery."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from deeptrack_cli.data.dataset import open_pairs
from deeptrack_cli.data.layout import dataset_fingerprint
from deeptrack_cli.files import write_json
from deeptrack_cli.model.checkpoint import check_classes, checkpoint_classes, load_checkpoint, model_from_checkpoint
from deeptrack_cli.model.inference import answer_classes, answer_velocities, predict_pairs
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.train.metrics import accuracy, confusion_matrix, per_class
from deeptrack_cli.train.pairs import PairSet, load_pairs
from deeptrack_cli.train.session import resolve_positions
from deeptrack_cli.viz.curves import plot_confusion
from deeptrack_cli.viz.gallery import pair_tile, save_rgb, tile_grid
from deeptrack_cli.viz.scatter import plot_velocity_scatter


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


def evaluate(model_path: str, data: str, positions: tuple[str, ...] = (), out_json: str | None = None,
             gallery: str | None = None, confusion_png: str | None = None, scatter: str | None = None,
             test_mirror: bool = False) -> Evaluation:
    """Run ``model_path`` on ``data`` (all positions unless given); write what is asked for."""
    checkpoint = load_checkpoint(model_path)
    model = model_from_checkpoint(checkpoint)
    classes = checkpoint_classes(checkpoint)
    runtime = pick_runtime()
    with open_pairs(data) as handle:
        check_classes(classes, np.asarray(handle.attrs["classes"]), model_path, data)
        names, _ = resolve_positions(handle, positions, ())
        pairs = load_pairs(handle, names, model.config.input_size, rows=model.config.input_rows)
        model = model.to(runtime.device, memory_format=torch.channels_last)
        outputs = predict_pairs(model, pairs.image1, pairs.image2, runtime, classes, test_mirror)
        result = score(pairs.label, answer_classes(outputs, classes), classes, names,
                       answer_velocities(outputs, classes), pairs.velocity)
        if gallery:
            misclassified_gallery(pairs, result.predicted, classes, Path(gallery), handle)
        fingerprint = dataset_fingerprint(handle)
    if scatter:
        plot_velocity_scatter(result.commanded, result.answered, Path(scatter))
    if confusion_png:
        plot_confusion(result.confusion, classes, Path(confusion_png), f"{Path(model_path).name} on {Path(data).name}")
    if out_json:
        payload = {**result.to_dict(), "model": str(model_path), "data": str(data), "dataset_fingerprint": fingerprint,
                   "trained_on_fingerprint": checkpoint.get("dataset_fingerprint")}
        write_json(out_json, payload)
    return result
