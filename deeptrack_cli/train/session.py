"""`deeptrack train`: open the dataset, pick its groups, decode once, fit, write the run folder.

A stop-and-go dataset trains the paper's network on positions; a continuous dataset trains the
follower on whole episodes. The recipe is the dataset kind's (``deeptrack_cli.train.kinds``).
"""

from __future__ import annotations

import dataclasses
import shutil
from collections.abc import Callable
from pathlib import Path

from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.runs import WEIGHTS, write_config
from deeptrack_cli.train import distributed
from deeptrack_cli.train.kinds import DatasetKind, dataset_kind
from deeptrack_cli.train.trainer import TrainResult


def train_model(config: TrainConfig, resume: bool = False, on_decode: Callable | None = None,
                on_progress: Callable | None = None, kind: DatasetKind | None = None) -> TrainResult:
    """The whole `train` command as a library call (``kind``: the data's, where the caller asked it already).

    Under torchrun this is one rank of a data-parallel training (deeptrack_cli.train.distributed).
    """
    kind = kind or dataset_kind(config.data)
    config = config.resolved(kind.name)
    made_here = not Path(config.out).exists()
    try:
        return _train(config, resume, on_decode, on_progress, kind)
    except Exception:
        # a run refused or failed before its first epoch was saved leaves no folder to block the next command
        folder = Path(config.out)
        if made_here and distributed.is_main() and folder.is_dir() and not (folder / WEIGHTS / "last.pt").exists():
            shutil.rmtree(folder, ignore_errors=True)
        raise


def _train(config: TrainConfig, resume: bool, on_decode: Callable | None, on_progress: Callable | None,
           kind: DatasetKind) -> TrainResult:
    with kind.open(config.data) as handle:
        info = kind.info(handle)
        train_names, val_names = kind.resolve(handle, config.train_positions, config.val_positions)
        distributed.check_world(len(train_names), config.batch_size, kind.unit)  # under torchrun
        network = config.network_config(len(info.classes), kind.name)  # its options checked before any write
        kind.check_start(config, info, resume)  # the preset, --init, a --resume's settings: before any write
        folder = distributed.open_shared_run_folder(config.out, resume)
        pairs = kind.decode(handle, train_names + val_names, network, config.gap_ticks, on_decode)
    if distributed.is_main():  # under torchrun rank 0 alone writes the run folder
        write_config(folder, {"train": config.to_dict(), "dataset": kind.dataset_record(
            info, **{f"train_{kind.unit}s": train_names, f"val_{kind.unit}s": val_names}), **_world_section(config),
            **_window_section(pairs)})
    held_out = pairs.subset(val_names) if val_names else None
    result = kind.fit(config, pairs.subset(train_names), held_out, info, folder, resume=resume,
                      on_progress=on_progress)
    if distributed.is_main():
        kind.after_fit(result, held_out, info, config, folder)
    return result


def _window_section(pairs) -> dict:
    """config.json's count of the pairs that fell back to the whole band (no target found in I1)."""
    if getattr(pairs, "placed", None) is None:
        return {}
    return {"window": {**dataclasses.asdict(pairs.window), "pairs": len(pairs),
                       "fallback_pairs": pairs.fallbacks}}


def _world_section(config: TrainConfig) -> dict:
    """config.json's record of a torchrun training: its world size, process group and batch per rank."""
    if not distributed.is_distributed():
        return {}
    return {"distributed": {"world_size": distributed.world_size(), "process_group": distributed.process_group(),
                            "batch_size_per_rank": distributed.rank_batch(config.batch_size)}}
