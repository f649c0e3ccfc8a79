"""`deeptrack cv`: the paper's Table 1, one model per fold, tested on the fold it never saw."""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from deeptrack_cli.backends import open_backend
from deeptrack_cli.configs.backend import BACKEND_FIELDS, RAY
from deeptrack_cli.configs.train import CVConfig
from deeptrack_cli.data.dataset import open_pairs
from deeptrack_cli.data.layout import POSITIONS_GROUP
from deeptrack_cli.data.split import split_for
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.model.checkpoint import load_checkpoint
from deeptrack_cli.model.inference import answer_classes, answer_velocities, predict, with_mirror_average
from deeptrack_cli.model.network import ModelConfig
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.presets import preset_config
from deeptrack_cli.runs import CONFIG_FILE, changed_settings, open_run_folder, write_config
from deeptrack_cli.train.evaluate import Evaluation, misclassified_gallery, score
from deeptrack_cli.train.pairs import PairSet
from deeptrack_cli.train.session import dataset_info, decode
from deeptrack_cli.train.table1 import (
    PAPER_MEAN,
    PAPER_TABLE1,
    csv_header,
    csv_row,
    paper_csv_row,
    table1_text,
    table_row,
)
from deeptrack_cli.train.trainer import RUN_ONLY_FIELDS as TRAIN_RUN_ONLY
from deeptrack_cli.train.trainer import fit
from deeptrack_cli.viz.curves import plot_confusion, plot_curves
from deeptrack_cli.viz.scatter import plot_velocity_scatter
from deeptrack_cli.workers import Backend, report, run_in_workers

FOLD_RESULT = "fold_result.json"


@dataclass
class CVResult:
    folder: Path
    accuracies: list[float]
    overall: Evaluation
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


def cross_validate(config: CVConfig, resume: bool = False, on_decode: Callable | None = None,
                   on_fold: Callable[[int, int], None] | None = None,
                   on_progress: Callable | None = None) -> CVResult:
    """Train and test one model per fold; a resumed run skips finished folds."""
    config = dataclasses.replace(config, train=config.train.resolved())
    with open_backend(config.backend, config.ray_address) as backend:
        return _cross_validate(config, resume, on_decode, on_fold, on_progress, backend)


def _cross_validate(config: CVConfig, resume: bool, on_decode: Callable | None,
                    on_fold: Callable[[int, int], None] | None, on_progress: Callable | None,
                    backend: Backend) -> CVResult:
    with open_pairs(config.train.data) as handle:
        info = dataset_info(handle)
        positions = sorted(handle[POSITIONS_GROUP])
        split = split_for(positions, info.fingerprint, config.train.data, config.split, config.folds, config.split_seed)
        folder = open_run_folder(config.out, resume)
        network = preset_config(config.train.preset, len(info.classes), config.train.heads)
        check_resumable(folder, config, network, info.fingerprint)
        pairs = decode(handle, positions, config.train.preset, len(info.classes), on_decode)
    write_json(folder / "split.json", split)
    write_config(folder, {"cv": config.to_dict(), "network": network.to_dict(),
                          "dataset": {"path": str(Path(config.train.data).resolve()),
                                      "fingerprint": info.fingerprint, "classes": info.classes.tolist()}})
    folds = split["folds"]
    todo = [k for k in range(len(folds)) if not (folder / f"fold_{k + 1}" / FOLD_RESULT).is_file()]
    together = todo if backend.name == RAY else _folds_together(todo, config.jobs)
    if len(together) > 1 or backend.name == RAY:
        _train_folds_in_parallel(config, folder, folds, together, on_fold, on_progress, backend)
    truth, predicted, answered, accuracies, rmse, single_view = [], [], [], [], [], []
    for k, held_out in enumerate(folds):
        result_file = folder / f"fold_{k + 1}" / FOLD_RESULT
        test = pairs.subset(held_out)
        if not result_file.is_file():
            if on_fold:
                on_fold(k + 1, len(folds))
            train_fold(config, info, folds, k, pairs.subset(folds_but(folds, k)), test, folder, on_progress)
        stored = json.loads(result_file.read_text())
        fold_pred = np.asarray(stored["predicted"])
        fold_velocity = np.asarray(stored["velocity"]) if "velocity" in stored else info.classes[fold_pred]
        truth.append(test.label)
        predicted.append(fold_pred)
        answered.append(fold_velocity)
        accuracies.append(float((fold_pred == test.label).mean()))
        single_view.append(stored.get("single_view_accuracy"))
        rmse.append(score(test.label, fold_pred, info.classes, held_out, fold_velocity, test.velocity).rmse)
    overall = score(np.concatenate(truth), np.concatenate(predicted), info.classes, positions,
                    np.concatenate(answered), np.concatenate([pairs.subset(fold).velocity for fold in folds]))
    result = CVResult(folder, accuracies, overall, folds, rmse,
                      single_view if None not in single_view else None)
    _write_outputs(result, info.classes)
    in_file_order = np.empty(len(pairs), dtype=np.int64)
    for held_out, fold_pred in zip(folds, predicted, strict=True):
        in_file_order[np.isin(pairs.position, held_out)] = fold_pred
    with open_pairs(config.train.data) as handle:
        misclassified_gallery(pairs, in_file_order, info.classes, folder / "misclassified.png", handle)
    return result


# settings that change how a cross-validation runs, not what it finds (the data: by its fingerprint)
RUN_ONLY_FIELDS = ("jobs", "out", *BACKEND_FIELDS, *(f"train.{name}" for name in TRAIN_RUN_ONLY))


def check_resumable(folder: Path, config: CVConfig, network: ModelConfig, fingerprint: str) -> None:
    """A resumed cross-validation continues only the run it was: the same settings, network and data.

    Without this, folds finished under other settings (another preset, test-time mirror off)
    would be mixed silently into the new table.
    """
    stored_file = folder / CONFIG_FILE
    if not stored_file.is_file():
        return
    stored = json.loads(stored_file.read_text())
    changed = changed_settings(stored.get("cv", {}), config.to_dict(), RUN_ONLY_FIELDS)
    if stored.get("dataset", {}).get("fingerprint") not in (None, fingerprint):
        changed.append("the dataset")
    for last in sorted(folder.glob("fold_*/weights/last.pt")):
        if ModelConfig.from_dict(dict(load_checkpoint(last).get("model_config", {}))) != network:
            changed.append(f"the network of {last.parent.parent.name}")
            break
    if changed:
        raise UserInputError(f"{folder} holds a cross-validation made with other settings ({', '.join(changed)}); "
                             "resume it with the same ones, or remove it or choose another --out to start afresh")


def folds_but(folds: list[list[str]], k: int) -> list[str]:
    """The training positions of fold ``k``: every other fold's."""
    return [p for i, fold in enumerate(folds) if i != k for p in fold]


def train_fold(config: CVConfig, info, folds: list[list[str]], k: int, train: PairSet, test: PairSet, folder: Path,
               on_progress: Callable | None = None) -> None:
    """Train fold ``k``'s model on ``train``, score it on ``test``, write its folder and fold_result.json."""
    fold_dir = open_run_folder(folder / f"fold_{k + 1}", resume=True)
    fold_config = dataclasses.replace(config.train, out=str(fold_dir), train_positions=tuple(folds_but(folds, k)),
                                      val_positions=tuple(folds[k]))
    trained = fit(fold_config, train, test, info, fold_dir, resume=True, on_progress=on_progress)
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
    write_json(fold_dir / FOLD_RESULT, result)


def _folds_together(todo: list[int], jobs: int) -> list[int]:
    """The folds to train ``jobs`` at a time; the rest (fewer than ``jobs``) train one by one after.

    A fold left to run alone in a worker would keep its share of the threads and leave the
    other cores idle; in this process it gets them all.
    """
    if jobs < 2 or len(todo) < 2:
        return []
    if len(todo) <= jobs:
        return todo
    return todo[:len(todo) - len(todo) % jobs]


def _fold_worker(config: CVConfig, folder: Path, folds: list[list[str]], k: int) -> int:
    """One fold in its own process: decode what it needs, train, score (see ``--jobs``)."""
    with open_pairs(config.train.data) as handle:
        info = dataset_info(handle)
        pairs = decode(handle, sorted(handle[POSITIONS_GROUP]), config.train.preset, len(info.classes))

    def progress(step: int, total: int, **_: object) -> None:
        report((k, step, total))

    train_fold(config, info, folds, k, pairs.subset(folds_but(folds, k)), pairs.subset(folds[k]), folder, progress)
    return k


def _train_folds_in_parallel(config: CVConfig, folder: Path, folds: list[list[str]], todo: list[int],
                             on_fold: Callable | None, on_progress: Callable | None, backend: Backend) -> None:
    """Folds ``todo`` in ``config.jobs`` processes at once, the CPU threads shared out between them.

    A small network does not keep two cores busy from one process; two folds side by side do.
    On Ray every fold is a task that reserves its threads' CPUs, and Ray runs as many at once as
    the cluster holds; the threads are shared out on this machine's cores as locally, so a fold
    trains the same bits on either backend.
    """
    if not todo:
        return
    jobs = min(config.jobs, len(todo))
    threads = config.train.threads or max(1, (os.cpu_count() or 1) // jobs)
    config = dataclasses.replace(config, train=dataclasses.replace(config.train, threads=threads))
    steps: dict[int, tuple[int, int]] = {}  # fold -> (step, total) as last reported

    def on_message(message: tuple[int, int, int]) -> None:
        k, step, total = message
        steps[k] = (step, total)
        if on_progress:
            done, total = (sum(v[i] for v in steps.values()) for i in (0, 1))
            on_progress(done, total, epoch=0, loss=0.0, rate=0.0)

    if on_fold:
        on_fold(todo[0] + 1, len(folds))
    run_in_workers(_fold_worker, [(config, folder, folds, k) for k in todo], jobs, on_message, backend,
                   shared=folder, cpus_per_job=threads)


def _write_outputs(result: CVResult, classes: np.ndarray) -> None:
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
