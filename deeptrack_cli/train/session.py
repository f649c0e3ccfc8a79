"""`deeptrack train`: open the dataset, pick positions, decode once, fit, write the run folder."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.data.dataset import open_pairs
from deeptrack_cli.data.episodes.layout import EPISODES_GROUP, episodes_fingerprint
from deeptrack_cli.data.episodes.reader import is_episode_file, open_episodes
from deeptrack_cli.data.layout import POSITIONS_GROUP, dataset_fingerprint
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.inference import answer_velocities, predict
from deeptrack_cli.model.runtime import pick_runtime
from deeptrack_cli.presets import preset_config
from deeptrack_cli.runs import write_config
from deeptrack_cli.train import distributed
from deeptrack_cli.train.episode_pairs import load_episode_pairs
from deeptrack_cli.train.follower import fit_follower
from deeptrack_cli.train.pairs import PairSet, load_pairs
from deeptrack_cli.train.trainer import DatasetInfo, TrainResult, fit
from deeptrack_cli.viz.curves import plot_curves, plot_follower_curves
from deeptrack_cli.viz.scatter import plot_velocity_scatter

VELOCITY_SCATTER = "velocity_scatter.png"  # written by `train` when it has validation positions


def dataset_info(handle: h5py.File) -> DatasetInfo:
    return DatasetInfo(handle.filename, dataset_fingerprint(handle), np.asarray(handle.attrs["classes"]),
                       json.loads(handle.attrs["config"]))


def episode_dataset_info(handle: h5py.File) -> DatasetInfo:
    return DatasetInfo(handle.filename, episodes_fingerprint(handle), np.asarray(handle.attrs["classes"]),
                       json.loads(handle.attrs["config"]))


def resolve_positions(handle: h5py.File, train: tuple[str, ...], val: tuple[str, ...]) -> tuple[list, list]:
    """Training and validation positions, checked against the file ('3' means '03')."""
    return resolve_groups(sorted(handle[POSITIONS_GROUP]), train, val, "position", 2)


def resolve_groups(available: list[str], train: tuple[str, ...], val: tuple[str, ...], unit: str,
                   digits: int) -> tuple[list, list]:
    """Training and validation groups (positions, or episodes) named as in the file or by number."""

    def normalize(names: tuple[str, ...]) -> list[str]:
        out = []
        for name in names:
            key = f"{int(name):0{digits}d}" if str(name).isdigit() else str(name)
            if key not in available:
                raise UserInputError(f"{unit} {name} is not in the dataset; it has {_listing(available)}")
            out.append(key)
        return out

    val_names = normalize(val)
    train_names = normalize(train) or [p for p in available if p not in val_names]
    if set(train_names) & set(val_names):
        raise UserInputError(f"a {unit} is in both the training and the validation set")
    return train_names, val_names


def _listing(names: list[str]) -> str:
    return ", ".join(names) if len(names) <= 24 else f"{names[0]}..{names[-1]}"


def decode(handle: h5py.File, positions: list[str], preset: str, classes: int,
           on_progress: Callable | None = None) -> PairSet:
    network = preset_config(preset, classes)
    return load_pairs(handle, positions, network.input_size, on_progress, rows=network.input_rows)


def train_model(config: TrainConfig, resume: bool = False, on_decode: Callable | None = None,
                on_progress: Callable | None = None) -> TrainResult:
    """The whole `train` command as a library call (a continuous dataset trains the follower)."""
    config = config.resolved()
    if is_episode_file(config.data):
        return train_follower(config, resume, on_decode, on_progress)
    return _train_pairs(config, resume, on_decode, on_progress)


def _train_pairs(config: TrainConfig, resume: bool, on_decode: Callable | None, on_progress: Callable | None
                 ) -> TrainResult:
    with open_pairs(config.data) as handle:
        info = dataset_info(handle)
        train_names, val_names = resolve_positions(handle, config.train_positions, config.val_positions)
        distributed.check_world(len(train_names), config.batch_size, "position")
        folder = distributed.open_shared_run_folder(config.out, resume)
        pairs = decode(handle, train_names + val_names, config.preset, len(info.classes), on_decode)
    if distributed.is_main():
        write_config(folder, {"train": config.to_dict(), "dataset": {
            "path": str(Path(config.data).resolve()), "fingerprint": info.fingerprint,
            "classes": info.classes.tolist(), "train_positions": train_names, "val_positions": val_names},
            **_world_section(config)})
    held_out = pairs.subset(val_names) if val_names else None
    result = fit(config, pairs.subset(train_names), held_out, info, folder, resume=resume, on_progress=on_progress)
    if distributed.is_main():
        plot_curves(result.history, folder / "curves.png")
        if held_out is not None:
            plot_held_out_velocity(result, held_out, info.classes, config, folder / VELOCITY_SCATTER)
    return result


def _world_section(config: TrainConfig) -> dict:
    """config.json's record of a torchrun training: its world size, process group and batch per rank."""
    if not distributed.is_distributed():
        return {}
    return {"distributed": {"world_size": distributed.world_size(), "process_group": distributed.process_group(),
                            "batch_size_per_rank": distributed.rank_batch(config.batch_size)}}


def plot_held_out_velocity(result: TrainResult, held_out: PairSet, classes: np.ndarray, config: TrainConfig,
                           path: Path) -> None:
    """Answered against commanded velocity of the last epoch's model on the validation positions.

    The same single-view answers as the last row of results.csv, so the plot and the printed RMSE agree.
    """
    runtime = pick_runtime(config.precision, config.threads)
    outputs = predict(result.model, held_out.image1, held_out.image2, runtime)
    plot_velocity_scatter(held_out.velocity, answer_velocities(outputs, classes), path)


def train_follower(config: TrainConfig, resume: bool = False, on_decode: Callable | None = None,
                   on_progress: Callable | None = None) -> TrainResult:
    """`deeptrack train` on a continuous dataset: the follower's heads on pairs of whole episodes."""
    with open_episodes(config.data) as handle:
        info = episode_dataset_info(handle)
        train_names, val_names = resolve_groups(sorted(handle[EPISODES_GROUP]), config.train_positions,
                                                config.val_positions, "episode", 4)
        distributed.check_world(len(train_names), config.batch_size, "episode")
        folder = distributed.open_shared_run_folder(config.out, resume)
        network = preset_config(config.preset, len(info.classes))
        pairs = load_episode_pairs(handle, train_names + val_names, network.input_size, config.gap_ticks, info.classes,
                                   on_decode, rows=network.input_rows)
    if distributed.is_main():
        write_config(folder, {"train": config.to_dict(), "dataset": {
            "path": str(Path(config.data).resolve()), "fingerprint": info.fingerprint, "kind": "continuous",
            "classes": info.classes.tolist(), "train_episodes": train_names, "val_episodes": val_names},
            **_world_section(config)})
    result = fit_follower(config, pairs.subset(train_names), pairs.subset(val_names) if val_names else None,
                          info, folder, resume=resume, on_progress=on_progress)
    if distributed.is_main():
        plot_follower_curves(result.history, folder / "curves.png")
    return result
