"""`deeptrack baseline`: every pair read without learning, scored per fold as `deeptrack cv` scores the network.

There is nothing to train, so a fold's figure is the baseline on that fold's pairs; the folds
are cut exactly as `cv` cuts them (or read from the same split file), so its rows stand beside
the network's and the paper's Table 1.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.baseline.reading import PairReader
from deeptrack_cli.configs.baseline import BaselineConfig
from deeptrack_cli.configs.collect import collect_config_from_dict
from deeptrack_cli.data.dataset import open_pairs, root_config
from deeptrack_cli.data.layout import POSITIONS_GROUP, dataset_fingerprint
from deeptrack_cli.data.split import split_for
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.formats import STOP_AND_GO, require_mode
from deeptrack_cli.runs import open_run_folder, write_config
from deeptrack_cli.train.metrics import confusion_matrix, per_class
from deeptrack_cli.train.table1 import (
    PAPER_MEAN,
    PAPER_TABLE1,
    csv_header,
    csv_row,
    mean_and_std,
    paper_csv_row,
    table1_text,
    table_row,
)
from deeptrack_cli.viz.curves import plot_confusion

FIGURE_ROWS = (("v_rmse", "v RMSE m/s"), ("w_rmse", "w RMSE rad/s"), ("not_found", "not found"))  # beside Table 1


@dataclass
class Readings:
    """Every pair as the baseline read it, in file order."""

    position: np.ndarray  # (N,) position name
    index: np.ndarray  # (N,) row within its position
    label: np.ndarray  # (N,) the stored label
    velocity: np.ndarray  # (N, 2) the stored command [v, w]
    estimate: np.ndarray  # (N, 2) the baseline's [v, w] (the fallback where the target was not found)
    predicted: np.ndarray  # (N,) the class nearest to the estimate
    found: np.ndarray  # (N,) bool, the target was found in both frames


@dataclass(frozen=True)
class Figures:
    """The baseline on a set of pairs."""

    pairs: int
    accuracy: float  # against the stored labels
    v_rmse: float  # m/s, against the stored commands
    w_rmse: float  # rad/s
    not_found: float  # share of pairs where the target was not found in I1 or I2, answered by the fallback
    accuracy_found: float  # accuracy on the pairs where it was found (NaN when there are none)


@dataclass
class BaselineResult:
    folder: Path
    folds: list[list[str]]
    per_fold: list[Figures]
    overall: Figures
    confusion: np.ndarray
    classes: np.ndarray
    fallback: np.ndarray  # [v, w] answered where the target was not found
    fallback_class: int

    @property
    def accuracies(self) -> list[float]:
        return [f.accuracy for f in self.per_fold]


def run_baseline(config: BaselineConfig, on_progress: Callable[[int, int], None] | None = None) -> BaselineResult:
    """Read every pair, score each fold, write the run folder; bad input fails before anything is written."""
    require_mode(config.data, STOP_AND_GO, "the baseline", "a dataset of pairs made by `deeptrack collect`")
    if Path(config.out).exists():
        raise UserInputError(f"run folder {config.out} exists; choose another --out")
    with open_pairs(config.data) as handle:
        fingerprint = dataset_fingerprint(handle)
        positions = sorted(handle[POSITIONS_GROUP])
        split = split_for(positions, fingerprint, config.data, config.split, config.folds, config.split_seed)
        classes = np.asarray(handle.attrs["classes"], dtype=np.float64)
        reader = PairReader.for_collection(collect_config_from_dict(root_config(handle)), classes)
        readings = read_pairs(handle, positions, reader, on_progress)
    folder = open_run_folder(config.out, resume=False)
    folds = split["folds"]
    result = BaselineResult(
        folder, folds, [figures(readings, np.isin(readings.position, fold)) for fold in folds],
        figures(readings, np.ones(len(readings.label), bool)),
        confusion_matrix(readings.label, readings.predicted, len(classes)), classes, reader.fallback,
        reader.fallback_label)
    write_json(folder / "split.json", split)
    write_config(folder, {"baseline": config.to_dict(), "dataset": {
        "path": str(Path(config.data).resolve()), "fingerprint": fingerprint, "classes": classes.tolist()}})
    _write_outputs(result, readings)
    return result


def read_pairs(handle: h5py.File, positions: list[str], reader: PairReader,
               on_progress: Callable[[int, int], None] | None = None) -> Readings:
    """The baseline's reading of every pair of ``positions``, one pair decoded at a time."""
    group = handle[POSITIONS_GROUP]
    total = sum(group[name]["label"].shape[0] for name in positions)
    names, rows, estimate, predicted, found = [], [], [], [], []
    for name in positions:
        pos = group[name]
        for i in range(pos["label"].shape[0]):
            reading = reader.read(pos["image1"][i], pos["image2"][i])
            names.append(name)
            rows.append(i)
            estimate.append(reading.velocity)
            predicted.append(reading.label)
            found.append(reading.found)
            if on_progress and (len(names) % 50 == 0 or len(names) == total):
                on_progress(len(names), total)
    label = np.concatenate([group[name]["label"][()] for name in positions]).astype(np.int64)
    velocity = np.concatenate([group[name]["velocity"][()] for name in positions]).astype(np.float64)
    return Readings(np.asarray(names), np.asarray(rows, dtype=np.int64), label, velocity,
                    np.asarray(estimate, dtype=np.float64).reshape(-1, 2), np.asarray(predicted, dtype=np.int64),
                    np.asarray(found, dtype=bool))


def figures(readings: Readings, keep: np.ndarray) -> Figures:
    """The figures of the pairs where ``keep`` is true."""
    correct = readings.predicted[keep] == readings.label[keep]
    error = readings.estimate[keep] - readings.velocity[keep]
    found = readings.found[keep]
    return Figures(
        pairs=int(keep.sum()), accuracy=float(correct.mean()),
        v_rmse=float(np.sqrt(np.mean(error[:, 0] ** 2))), w_rmse=float(np.sqrt(np.mean(error[:, 1] ** 2))),
        not_found=float(1 - found.mean()), accuracy_found=float(correct[found].mean()) if found.any() else float("nan"),
    )


def _write_outputs(result: BaselineResult, readings: Readings) -> None:
    folder, k = result.folder, len(result.folds)
    mean, std = mean_and_std(result.accuracies)
    write_json(folder / "baseline.json", {
        "accuracy_per_fold": result.accuracies, "mean": mean, "std": std, "folds": result.folds,
        "per_fold": [{"positions": fold, **dataclasses.asdict(f)} for fold, f in zip(result.folds, result.per_fold,
                                                                                      strict=True)],
        "overall": {**dataclasses.asdict(result.overall), "classes": result.classes.tolist(),
                    "confusion": result.confusion.tolist(), "per_class": per_class(result.confusion)},
        "fallback": {"velocity": result.fallback.tolist(), "class": result.fallback_class},
        "paper": {"accuracy_per_fold": list(PAPER_TABLE1), "mean": PAPER_MEAN},
    })
    write_csv(folder / "baseline.csv", [
        csv_header(k), csv_row("baseline", result.accuracies), paper_csv_row(k),
        *[csv_row(label, [getattr(f, name) for f in result.per_fold]) for name, label in FIGURE_ROWS],
    ])
    write_csv(folder / "pairs.csv", [
        {"position": p, "index": int(i), "label": int(t), "predicted": int(c), "found": bool(ok),
         "v": float(vw[0]), "w": float(vw[1]), "v_estimate": float(e[0]), "w_estimate": float(e[1])}
        for p, i, t, c, ok, vw, e in zip(readings.position, readings.index, readings.label, readings.predicted,
                                         readings.found, readings.velocity, readings.estimate, strict=True)])
    plot_confusion(result.confusion, result.classes, folder / "confusion.png", "baseline, every pair")


def format_baseline(result: BaselineResult) -> str:
    """Table 1 with the baseline's row, then its velocity errors and detection failures per fold."""
    lines = [table1_text(result.accuracies, "baseline")]
    lines += [table_row(label, [getattr(f, name) for f in result.per_fold]) for name, label in FIGURE_ROWS]
    o = result.overall
    v, w = result.fallback
    lines.append(f"all {o.pairs} pairs: accuracy {o.accuracy:.3f} ({o.accuracy_found:.3f} where the target was "
                 f"found), v RMSE {o.v_rmse:.3f} m/s, w RMSE {o.w_rmse:.3f} rad/s; not found in "
                 f"{100 * o.not_found:.1f} % of pairs, answered [{v:.2f}, {w:+.2f}] (class {result.fallback_class})")
    return "\n".join(lines)
