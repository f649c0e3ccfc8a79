"""The stop-and-go dataset (`deeptrack collect`): image pairs grouped by position, the paper's Table 1.

Training code is imported where it is used: `info` and `collect` read this module without torch.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import h5py
import numpy as np

from deeptrack_cli.configs.world import stored_world
from deeptrack_cli.data import dataset
from deeptrack_cli.data.layout import POSITIONS_GROUP, dataset_fingerprint
from deeptrack_cli.data.robot_labels import labels_line
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.formats import STOP_AND_GO
from deeptrack_cli.runs import open_run_folder
from deeptrack_cli.train.kinds.base import FOLD_RESULT, DatasetInfo, DatasetKind, folds_but
from deeptrack_cli.train.table1 import (
    PAPER_MEAN,
    PAPER_TABLE1,
    csv_header,
    csv_row,
    paper_csv_row,
    table1_text,
    table_row,
)

if TYPE_CHECKING:
    from deeptrack_cli.train.evaluate import Evaluation

VELOCITY_SCATTER = "velocity_scatter.png"  # written by `train` when it has validation positions
CV_FILES = "cv.json, cv.csv, per_class.csv, confusion.png, misclassified.png, velocity_scatter.png"


@dataclass
class CVResult:
    folder: Path
    accuracies: list[float]
    overall: Evaluation  # every held-out pair of every fold
    folds: list[list[str]]
    rmse: list[tuple[float, float]]  # per fold, of the answered v and w against the commanded ones
    # per fold, without test-time mirror averaging (None: the accuracies are single-view already)
    single_view: list[float] | None = None

    @property
    def mean(self) -> float:
        return float(np.mean(self.accuracies))

    @property
    def std(self) -> float:
        return float(np.std(self.accuracies, ddof=1)) if len(self.accuracies) > 1 else 0.0


class PairKind(DatasetKind):
    name = STOP_AND_GO
    unit = "position"
    digits = 2
    group_name = POSITIONS_GROUP
    repair = dataset.REPAIR

    def open(self, path: str | Path) -> h5py.File:
        return dataset.open_pairs(path)

    def fingerprint(self, handle: h5py.File) -> str:
        return dataset_fingerprint(handle)

    def summarize(self, handle: h5py.File) -> dataset.DatasetSummary:
        return dataset.summarize(handle)

    def check(self, handle: h5py.File) -> list[str]:
        return dataset.check(handle)

    def gallery(self, handle: h5py.File) -> np.ndarray:
        return dataset.class_gallery(handle)

    def format_summary(self, summary: dataset.DatasetSummary) -> str:
        return format_summary(summary)

    def dataset_record(self, info: DatasetInfo, **groups: list[str]) -> dict:
        return {"path": str(Path(info.path).resolve()), "fingerprint": info.fingerprint,
                "classes": info.classes.tolist(), **groups}

    def decode(self, handle, names, network, gap_ticks, on_progress=None):
        # torch: `info` and the CLI's start read this module without it
        from deeptrack_cli.train.pairs import load_pairs

        return load_pairs(handle, names, network.input_size, on_progress, rows=network.input_rows,
                          window=network.window_spec)

    def fit(self, config, train, val, info, folder, resume=False, on_progress=None):
        # torch: `info` and the CLI's start read this module without it
        from deeptrack_cli.train.trainer import fit

        return fit(config, train, val, info, folder, resume=resume, on_progress=on_progress)

    def check_start(self, config, info: DatasetInfo, resume: bool = False) -> None:
        # torch: `info` and the CLI's start read this module without it
        from deeptrack_cli.train.trainer import check_start

        check_start(config, info, self.name, resume)

    def after_fit(self, result, val, info: DatasetInfo, config, folder: Path) -> None:
        """Curves, and the last epoch's answered against commanded velocity on the validation positions.

        The same single-view answers as the last row of results.csv, so the plot and the printed RMSE agree.
        """
        # torch, matplotlib: `info` and the CLI's start read this module without them
        from deeptrack_cli.model.inference import answer_velocities, predict
        from deeptrack_cli.model.runtime import pick_runtime
        from deeptrack_cli.viz.curves import plot_curves
        from deeptrack_cli.viz.scatter import plot_velocity_scatter

        plot_curves(result.history, folder / "curves.png")
        if val is not None:
            runtime = pick_runtime(config.precision, config.threads)
            outputs = predict(result.model, val.image1, val.image2, runtime)
            plot_velocity_scatter(val.velocity, answer_velocities(outputs, info.classes), folder / VELOCITY_SCATTER)

    def train_summary(self, result) -> str:
        last = result.final
        return (f"trained {len(result.history)} epochs on {result.runtime}: train loss "
                f"{last['train_loss']:.4f}, train accuracy {last['train_accuracy']:.4f}, "
                f"held-out accuracy {last['val_accuracy']:.4f}, v RMSE {last['val_v_rmse']:.3f} m/s, "
                f"w RMSE {last['val_w_rmse']:.3f} rad/s")

    def train_fold(self, config, info, folds, k, train, test, folder, on_progress=None) -> None:
        """Train on the other folds (fold ``k`` the validation), score the last epoch's model on fold ``k``."""
        import torch

        # torch, matplotlib: `info` and the CLI's start read this module without them
        from deeptrack_cli.model.inference import answer_classes, answer_velocities, predict, with_mirror_average
        from deeptrack_cli.model.runtime import pick_runtime
        from deeptrack_cli.viz.curves import plot_curves

        fold_dir = open_run_folder(folder / f"fold_{k + 1}", resume=True)
        fold_config = dataclasses.replace(config.train, out=str(fold_dir), train_positions=tuple(folds_but(folds, k)),
                                          val_positions=tuple(folds[k]))
        trained = self.fit(fold_config, train, test, info, fold_dir, resume=True, on_progress=on_progress)
        plot_curves(trained.history, fold_dir / "curves.png")
        runtime = pick_runtime(config.train.precision, config.train.threads)
        model = trained.model.to(runtime.device, memory_format=torch.channels_last)
        single = predict(model, test.image1, test.image2, runtime)
        outputs = (with_mirror_average(model, single, test.image1, test.image2, runtime, info.classes)
                   if config.test_mirror else single)
        predicted = answer_classes(outputs, info.classes)
        result = {"held_out": folds[k], "predicted": predicted.tolist(),
                  "velocity": answer_velocities(outputs, info.classes).round(5).tolist(),
                  "accuracy": float((predicted == test.label).mean())}
        if config.test_mirror:  # the single view's accuracy too, so the averaging's worth is on record
            result["single_view_accuracy"] = float((answer_classes(single, info.classes) == test.label).mean())
        if test.placed is not None:  # pairs whose target the detector missed in I1 saw the whole band
            result["window_fallbacks"] = {"held_out": test.fallbacks, "train": train.fallbacks}
        write_json(fold_dir / FOLD_RESULT, result)

    def cv_result(self, config, info, groups, folds, folder, load) -> CVResult:
        """Table 1 from the folds' stored answers, the overall figures of every held-out pair, the gallery."""
        # torch, matplotlib: `info` and the CLI's start read this module without them
        from deeptrack_cli.train.evaluate import misclassified_gallery, score

        pairs = load()
        truth, predicted, answered, accuracies, rmse, single_view = [], [], [], [], [], []
        for k, held_out in enumerate(folds):
            stored = json.loads((folder / f"fold_{k + 1}" / FOLD_RESULT).read_text())
            test = pairs.subset(held_out)
            fold_pred = np.asarray(stored["predicted"])
            fold_velocity = np.asarray(stored["velocity"]) if "velocity" in stored else info.classes[fold_pred]
            truth.append(test.label)
            predicted.append(fold_pred)
            answered.append(fold_velocity)
            accuracies.append(float((fold_pred == test.label).mean()))
            single_view.append(stored.get("single_view_accuracy"))
            rmse.append(score(test.label, fold_pred, info.classes, held_out, fold_velocity, test.velocity).rmse)
        overall = score(np.concatenate(truth), np.concatenate(predicted), info.classes, groups,
                        np.concatenate(answered), np.concatenate([pairs.subset(fold).velocity for fold in folds]))
        result = CVResult(folder, accuracies, overall, folds, rmse, single_view if None not in single_view else None)
        _write_cv_outputs(result, info.classes)
        in_file_order = np.empty(len(pairs), dtype=np.int64)
        for held_out, fold_pred in zip(folds, predicted, strict=True):
            in_file_order[np.isin(pairs.position, held_out)] = fold_pred
        with self.open(config.train.data) as handle:
            misclassified_gallery(pairs, in_file_order, info.classes, folder / "misclassified.png", handle)
        return result

    def format_cv(self, result: CVResult) -> str:
        return f"{format_table1(result)}\nwrote {result.folder}/{CV_FILES}"

    def evaluate(self, config):
        # torch, matplotlib: `info` and the CLI's start read this module without them
        from deeptrack_cli.train.evaluate import evaluate_pairs

        return evaluate_pairs(self, config.model, config.data, config.positions, config.json, config.gallery,
                              config.confusion, config.scatter, config.test_mirror)

    def format_evaluation(self, result, config) -> str:
        v_rmse, w_rmse = result.rmse
        averaged = " (each pair's answer averaged with its mirrored pair's)" if config.test_mirror else ""
        lines = [f"accuracy {result.accuracy:.4f}{averaged} on {len(result.truth)} pairs "
                 f"at positions {', '.join(result.positions)}; answered velocity RMSE v {v_rmse:.3f} m/s, "
                 f"w {w_rmse:.3f} rad/s", "class  v      w       support  precision  recall"]
        lines += [f"{row['class']:>5}  {v:.2f}  {w:+.2f}  {row['support']:>7}  {row['precision']:>9.3f}  "
                  f"{row['recall']:>6.3f}" for row, (v, w) in zip(result.per_class, result.classes, strict=True)]
        lines.append("confusion (rows true, columns predicted)")
        lines += ["  " + " ".join(f"{n:>5}" for n in line) for line in result.confusion]
        return "\n".join(lines)


def _write_cv_outputs(result: CVResult, classes: np.ndarray) -> None:
    # matplotlib: `info` and the CLI's start read this module without it
    from deeptrack_cli.viz.curves import plot_confusion
    from deeptrack_cli.viz.scatter import plot_velocity_scatter

    folder = result.folder
    payload = {
        "accuracy_per_fold": result.accuracies, "mean": result.mean, "std": result.std,
        "v_rmse_per_fold": [v for v, _ in result.rmse], "w_rmse_per_fold": [w for _, w in result.rmse],
        "test_mirror": result.single_view is not None, "single_view_accuracy_per_fold": result.single_view,
        "folds": result.folds, "paper": {"accuracy_per_fold": list(PAPER_TABLE1), "mean": PAPER_MEAN},
        "overall": result.overall.to_dict(),
    }
    write_json(folder / "cv.json", payload)
    k = len(result.accuracies)
    rows = [csv_header(k), csv_row("this run", result.accuracies), paper_csv_row(k)]
    if result.single_view is not None:
        rows.insert(2, csv_row("this run, single view", result.single_view))
    rows += [csv_row(name, [pair[index] for pair in result.rmse])
             for index, name in enumerate(("v RMSE m/s", "w RMSE rad/s"))]
    write_csv(folder / "cv.csv", rows)
    plot_velocity_scatter(result.overall.commanded, result.overall.answered, folder / "velocity_scatter.png")
    write_csv(folder / "per_class.csv", [{**row, "v": v, "w": w} for row, (v, w) in
                                         zip(result.overall.per_class, classes, strict=True)],
              fieldnames=["class", "v", "w", "support", "precision", "recall", "f1"])
    plot_confusion(result.overall.confusion, classes, folder / "confusion.png", "all folds, held-out pairs")


def format_table1(result: CVResult) -> str:
    """This run's accuracy per fold beside the paper's; the paper's per-fold row only for 5 folds."""
    if result.single_view is None:
        lines = table1_text(result.accuracies).split("\n")
    else:  # the answer averaged with the mirrored pair's is the row; the single view's below it
        lines = table1_text(result.accuracies, "mirror-averaged").split("\n")
        lines.insert(3, table_row("single view", result.single_view))
    lines += ["", "answered velocity against the commanded one (RMSE)"]
    lines += [table_row(name, [pair[index] for pair in result.rmse])
              for index, name in enumerate(("v m/s", "w rad/s"))]
    return "\n".join(lines)


def format_summary(s: dataset.DatasetSummary) -> str:
    lines = [
        f"file            {s.path}",
        f"fingerprint     {s.fingerprint}",
        f"positions       {s.positions}",
        f"pairs           {s.pairs}",
        f"image size      {s.image_size[0]}x{s.image_size[1]}",
        f"seed            {s.seed}",
        f"step seconds    {s.config.get('step_seconds')}",
        f"sampling        {s.config.get('sampling')}",
        f"world           {stored_world(s.config).describe()}",
        f"visible         {100 * s.visible_fraction:.2f} % of pairs show the target in I2",
        f"robot labels    {labels_line(s.robot_labels)}",
        "",
        "class  v (m/s)  w (rad/s)  pairs   share",
    ]
    for k, ((v, w), n) in enumerate(zip(s.classes, s.histogram, strict=True)):
        lines.append(f"{k:>5}  {v:>7.2f}  {w:>9.2f}  {n:>5}  {100 * n / max(s.pairs, 1):5.1f} %")
    lines += ["", "position  forward  lateral  " + " ".join(f"{k:>4}" for k in range(len(s.classes)))]
    for name, hist in s.per_position.items():
        f, lat = s.placements[name]
        lines.append(f"{name:>8}  {f:>7.2f}  {lat:>7.2f}  " + " ".join(f"{n:>4}" for n in hist))
    lines += ["", "config", json.dumps(s.config, indent=2)]
    return "\n".join(lines)


PAIR_KIND = PairKind()
