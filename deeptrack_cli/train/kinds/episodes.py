"""The continuous dataset (`collect --mode continuous`): frames grouped by episode, the follower's heads.

Each cross-validation fold's follower trains on the other folds' episodes for the preset's
epochs and is scored once, after its last epoch, on the episodes it never saw: the held-out
fold chooses nothing (no epoch, no threshold). The figures are those of `deeptrack evaluate`
on a continuous file: pose errors, velocity RMSE, visibility and class accuracy.
Training code is imported where it is used: `info` reads this module without torch.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.data.episodes import reader
from deeptrack_cli.data.episodes.layout import EPISODES_GROUP, episodes_fingerprint
from deeptrack_cli.files import write_csv, write_json
from deeptrack_cli.formats import CONTINUOUS
from deeptrack_cli.runs import open_run_folder, write_config
from deeptrack_cli.train.kinds.base import FOLD_RESULT, DatasetInfo, DatasetKind, folds_but
from deeptrack_cli.train.table1 import csv_row, mean_and_std, table_header, table_row

STORED_KIND = "continuous"  # what a run folder's config.json calls this kind of data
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


class EpisodeKind(DatasetKind):
    name = CONTINUOUS
    unit = "episode"
    digits = 4
    group_name = EPISODES_GROUP
    repair = reader.REPAIR

    def open(self, path: str | Path) -> h5py.File:
        return reader.open_episodes(path)

    def open_to_inspect(self, path: str | Path) -> h5py.File:
        return reader.open_episodes(path, every_episode=False)

    def fingerprint(self, handle: h5py.File) -> str:
        return episodes_fingerprint(handle)

    def summarize(self, handle: h5py.File) -> reader.EpisodeSummary:
        return reader.summarize_episodes(handle)

    def check(self, handle: h5py.File) -> list[str]:
        return reader.check_episodes(handle)

    def gallery(self, handle: h5py.File) -> np.ndarray:
        return reader.episode_gallery(handle)

    def format_summary(self, summary: reader.EpisodeSummary) -> str:
        return reader.format_episode_summary(summary)

    def dataset_record(self, info: DatasetInfo, **groups: list[str]) -> dict:
        return {"path": str(Path(info.path).resolve()), "fingerprint": info.fingerprint, "kind": STORED_KIND,
                "classes": info.classes.tolist(), **groups}

    def decode(self, handle, names, network, gap_ticks, on_progress=None):
        # torch: `info` and the CLI's start read this module without it
        from deeptrack_cli.train.pairs import load_episode_pairs

        return load_episode_pairs(handle, names, network.input_size, gap_ticks, np.asarray(handle.attrs["classes"]),
                                  on_progress, rows=network.input_rows, window=network.window_spec)

    def fit(self, config, train, val, info, folder, resume=False, on_progress=None):
        # torch: `info` and the CLI's start read this module without it
        from deeptrack_cli.train.follower import fit_follower

        return fit_follower(config, train, val, info, folder, resume=resume, on_progress=on_progress)

    def check_start(self, config, info: DatasetInfo, resume: bool = False) -> None:
        # torch: `info` and the CLI's start read this module without it
        from deeptrack_cli.train.follower import FOLLOWER
        from deeptrack_cli.train.trainer import check_start

        check_start(config, info, self.name, resume, FOLLOWER)

    def after_fit(self, result, val, info: DatasetInfo, config, folder: Path) -> None:
        # matplotlib: `info` and the CLI's start read this module without it
        from deeptrack_cli.viz.curves import plot_follower_curves

        plot_follower_curves(result.history, folder / "curves.png")

    def train_summary(self, result) -> str:
        last = result.final
        return (f"trained the follower {len(result.history)} epochs on {result.runtime}: train loss "
                f"{last['train_loss']:.4f}, held out: loss {last['val_loss']:.4f}, distance "
                f"{last['val_distance_mae_m']:.3f} m, bearing {last['val_bearing_mae_deg']:.2f} deg, heading "
                f"{last['val_heading_mae_deg']:.2f} deg (mean absolute errors), v RMSE {last['val_v_rmse']:.3f} "
                f"m/s, w RMSE {last['val_w_rmse']:.3f} rad/s, class accuracy {last['val_accuracy']:.3f}")

    def train_fold(self, config, info, folds, k, train, test, folder, on_progress=None) -> None:
        """Train on the other folds without validation, score after the last epoch on fold ``k``."""
        # torch: `info` and the CLI's start read this module without it
        from deeptrack_cli.model.runtime import pick_runtime
        from deeptrack_cli.train.follower import follower_tasks, validate_follower

        fold_dir = open_run_folder(folder / f"fold_{k + 1}", resume=True)
        train_names = folds_but(folds, k)
        fold_config = dataclasses.replace(config.train, out=str(fold_dir), train_positions=tuple(train_names),
                                          val_positions=())
        write_config(fold_dir, {"train": fold_config.to_dict(), "held_out_episodes": folds[k]})
        trained = self.fit(fold_config, train, None, info, fold_dir, resume=True,
                           on_progress=on_progress)
        self.after_fit(trained, None, info, fold_config, fold_dir)
        runtime = pick_runtime(config.train.precision, config.train.threads)
        model = trained.model.to(runtime.device)
        tasks = follower_tasks(fold_config, model.config.heads, info.classes)
        figures = validate_follower(model, test, runtime, tasks)
        write_json(fold_dir / FOLD_RESULT, {"held_out": folds[k], "figures": figures})

    def cv_result(self, config, info, groups, folds, folder, load) -> FollowerCVResult:
        """Every fold's held-out figures, their mean and standard deviation (nothing to decode)."""
        per_fold = [json.loads((folder / f"fold_{k + 1}" / FOLD_RESULT).read_text())["figures"]
                    for k in range(len(folds))]
        result = FollowerCVResult(folder, folds, per_fold)
        summary = result.summary()
        write_json(folder / "cv.json", {"kind": STORED_KIND, "folds": result.folds,
                                        "per_fold": result.per_fold, "summary": summary})
        rows = [["figure", *[f"fold_{i + 1}" for i in range(len(result.folds))], "mean", "std"]]
        rows += [csv_row(name.removeprefix("val_"), result.values(name)) for name in FIGURES]
        write_csv(folder / "cv.csv", rows)
        return result

    def format_cv(self, result: FollowerCVResult) -> str:
        """Each head's held-out figure per fold, with mean and std."""
        lines = ["Follower heads on the held-out fold (whole episodes)", table_header(len(result.folds))]
        lines += [table_row(label, result.values(name)) for name, label in FIGURES.items()]
        lines.append(f"wrote {result.folder}/cv.json, cv.csv")
        return "\n".join(lines)

    def evaluate(self, config):
        # torch, matplotlib: `info` and the CLI's start read this module without them
        from deeptrack_cli.train.evaluate import evaluate_episodes

        return evaluate_episodes(self, config.model, config.data, config.positions, config.json, config.scatter)

    def format_evaluation(self, result, config) -> str:
        f = result.figures
        return (f"{result.pairs} pairs of {len(result.episodes)} episodes: distance error "
                f"{f['val_distance_mae_m']:.3f} m, bearing {f['val_bearing_mae_deg']:.2f} deg, heading "
                f"{f['val_heading_mae_deg']:.2f} deg (mean absolute); "
                f"v RMSE {f['val_v_rmse']:.3f} m/s, w RMSE {f['val_w_rmse']:.3f} rad/s; visibility accuracy "
                f"{f['val_visible_accuracy']:.3f}, class accuracy {f['val_accuracy']:.3f}"
                + self._free_range_text(f))

    @staticmethod
    def _free_range_text(f: dict) -> str:
        """The free-range head's figures, where the model has one and the data its truth (a drawn world)."""
        mae = f.get("val_free_range_mae_m", math.nan)
        if not math.isfinite(mae):
            return ""
        return (f"; free range {mae:.3f} m off (mean absolute), {f['val_free_range_near_mae_m']:.3f} m in the bins "
                "nearer than 1.5 m")


EPISODE_KIND = EpisodeKind()
