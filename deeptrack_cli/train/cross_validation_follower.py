"""`deeptrack cv` on a continuous dataset: the follower's heads, k folds of whole episodes.

Each fold's network is trained on the other folds' episodes for the preset's epochs and
scored once, after its last epoch, on the episodes it never saw: the held-out fold chooses
nothing (no epoch, no threshold). The figures are those of `deeptrack evaluate` on a
continuous file: pose errors, velocity RMSE, visibility and class accuracy.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deeptrack_cli.backends import open_backend
from deeptrack_cli.configs.backend import RAY
from deeptrack_cli.configs.train import CVConfig
from deeptrack_cli.data.episodes.layout import EPISODES_GROUP
from deeptrack_cli.data.episodes.reader import open_episodes
from deeptrack_cli.data.split import split_for
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.presets import preset_config
from deeptrack_cli.runs import open_run_folder, write_config
from deeptrack_cli.train.cross_validation import FOLD_RESULT, check_resumable, folds_but
from deeptrack_cli.train.episode_pairs import EpisodePairs, load_episode_pairs
from deeptrack_cli.train.follower import fit_follower, follower_tasks, validate_follower
from deeptrack_cli.train.session import episode_dataset_info
from deeptrack_cli.train.table1 import csv_row, mean_and_std, table_header, table_row
from deeptrack_cli.train.trainer import DatasetInfo
from deeptrack_cli.viz.curves import plot_follower_curves
from deeptrack_cli.workers import Backend, report, run_in_workers

FIGURES = {  # figure -> how the table names it
    "val_distance_mae_m": "distance MAE m", "val_bearing_mae_deg": "bearing MAE deg",
    "val_heading_mae_deg": "heading MAE deg", "val_v_rmse": "v RMSE m/s", "val_w_rmse": "w RMSE rad/s",
    "val_visible_accuracy": "visibility acc", "val_accuracy": "class accuracy",
}


@dataclass
class FollowerCVResult:
    folder: Path
    folds: list[list[str]]
    per_fold: list[dict[str, float]]  # the held-out figures of each fold

    def summary(self) -> dict[str, dict[str, float]]:
        """Mean and (sample) standard deviation of every figure over the folds."""
        out = {}
        for name in FIGURES:
            mean, std = mean_and_std(self.values(name))
            out[name.removeprefix("val_")] = {"mean": mean, "std": std}
        return out

    def values(self, name: str) -> list[float]:
        """Figure ``name`` of every fold, in fold order."""
        return [fold[name] for fold in self.per_fold]


def cross_validate_follower(config: CVConfig, resume: bool = False, on_decode: Callable | None = None,
                            on_fold: Callable[[int, int], None] | None = None,
                            on_progress: Callable | None = None) -> FollowerCVResult:
    """Train and score one follower per fold of whole episodes; a resumed run skips finished folds."""
    config = dataclasses.replace(config, train=config.train.resolved())
    with open_backend(config.backend, config.ray_address) as backend:
        return _cross_validate(config, resume, on_decode, on_fold, on_progress, backend)


def _cross_validate(config: CVConfig, resume: bool, on_decode: Callable | None,
                    on_fold: Callable[[int, int], None] | None, on_progress: Callable | None,
                    backend: Backend) -> FollowerCVResult:
    with open_episodes(config.train.data) as handle:
        info = episode_dataset_info(handle)
        names = sorted(handle[EPISODES_GROUP])
        split = split_for(names, info.fingerprint, config.train.data, config.split, config.folds, config.split_seed)
        folder = open_run_folder(config.out, resume)
    check_resumable(folder, config, preset_config(config.train.preset, len(info.classes), config.train.heads),
                    info.fingerprint)
    write_json(folder / "split.json", split)
    write_config(folder, {"cv": config.to_dict(), "dataset": {
        "path": str(Path(config.train.data).resolve()), "fingerprint": info.fingerprint, "kind": "continuous",
        "classes": info.classes.tolist()}})
    folds = split["folds"]
    todo = [k for k in range(len(folds)) if not (folder / f"fold_{k + 1}" / FOLD_RESULT).is_file()]
    if todo:
        _train_missing(config, info, folds, todo, folder, on_decode, on_fold, on_progress, backend)
    per_fold = [json.loads((folder / f"fold_{k + 1}" / FOLD_RESULT).read_text())["figures"] for k in range(len(folds))]
    result = FollowerCVResult(folder, folds, per_fold)
    _write_outputs(result)
    return result


def _train_missing(config: CVConfig, info: DatasetInfo, folds: list[list[str]], todo: list[int], folder: Path,
                   on_decode: Callable | None, on_fold: Callable | None, on_progress: Callable | None,
                   backend: Backend) -> None:
    """The folds not finished yet: side by side in processes (``--jobs``) or Ray tasks, else here."""
    if config.jobs > 1 and len(todo) > 1 or backend.name == RAY:
        jobs = min(config.jobs, len(todo))
        threads = config.train.threads or max(1, (os.cpu_count() or 1) // jobs)
        config = dataclasses.replace(config, train=dataclasses.replace(config.train, threads=threads))
        if on_fold:
            on_fold(todo[0] + 1, len(folds))
        run_in_workers(_fold_worker, [(config, folder, folds, k) for k in todo], jobs, lambda _message: None,
                       backend, shared=folder, cpus_per_job=threads)
        return
    pairs = _load_pairs(config, on_decode)
    for k in todo:
        if on_fold:
            on_fold(k + 1, len(folds))
        train_follower_fold(config, info, folds, k, pairs, folder, on_progress)


def _load_pairs(config: CVConfig, on_decode: Callable | None = None) -> EpisodePairs:
    with open_episodes(config.train.data) as handle:
        classes = np.asarray(handle.attrs["classes"])
        network = preset_config(config.train.preset, len(classes))
        return load_episode_pairs(handle, sorted(handle[EPISODES_GROUP]), network.input_size, config.train.gap_ticks,
                                  classes, on_decode, rows=network.input_rows)


def train_follower_fold(config: CVConfig, info: DatasetInfo, folds: list[list[str]], k: int, pairs: EpisodePairs,
                        folder: Path, on_progress: Callable | None = None) -> None:
    """Fold ``k``: train on the other folds, score after the last epoch on fold ``k``, write its folder."""
    fold_dir = open_run_folder(folder / f"fold_{k + 1}", resume=True)
    train_names = folds_but(folds, k)
    fold_config = dataclasses.replace(config.train, out=str(fold_dir), train_positions=tuple(train_names),
                                      val_positions=())
    write_config(fold_dir, {"train": fold_config.to_dict(), "held_out_episodes": folds[k]})
    trained = fit_follower(fold_config, pairs.subset(train_names), None, info, fold_dir, resume=True,
                           on_progress=on_progress)
    plot_follower_curves(trained.history, fold_dir / "curves.png")
    runtime = pick_runtime(config.train.precision, config.train.threads)
    model = trained.model.to(runtime.device)
    tasks = follower_tasks(fold_config, model.config.heads, info.classes)
    figures = validate_follower(model, pairs.subset(folds[k]), runtime, tasks)
    write_json(fold_dir / FOLD_RESULT, {"held_out": folds[k], "figures": figures})


def _fold_worker(config: CVConfig, folder: Path, folds: list[list[str]], k: int) -> int:
    """One fold in its own process (``--jobs``): decode, train, score."""
    with open_episodes(config.train.data) as handle:
        info = episode_dataset_info(handle)
    pairs = _load_pairs(config)

    def progress(step: int, total: int, **_: object) -> None:
        report((k, step, total))

    train_follower_fold(config, info, folds, k, pairs, folder, progress)
    return k


def _write_outputs(result: FollowerCVResult) -> None:
    summary = result.summary()
    write_json(result.folder / "cv.json", {"kind": "continuous", "folds": result.folds,
                                           "per_fold": result.per_fold, "summary": summary})
    rows = [["figure", *[f"fold_{i + 1}" for i in range(len(result.folds))], "mean", "std"]]
    rows += [csv_row(name.removeprefix("val_"), result.values(name)) for name in FIGURES]
    write_csv(result.folder / "cv.csv", rows)


def format_follower_table(result: FollowerCVResult) -> str:
    """Each head's held-out figure per fold, with mean and std."""
    lines = ["Follower heads on the held-out fold (whole episodes)", table_header(len(result.folds))]
    lines += [table_row(label, result.values(name)) for name, label in FIGURES.items()]
    return "\n".join(lines)
