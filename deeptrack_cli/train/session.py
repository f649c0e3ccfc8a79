"""`deeptrack train`: open the dataset, pick its groups, decode once, fit, write the run folder.

A pair dataset trains the paper's network on positions; a continuous dataset trains the
follower on whole episodes. The recipe is the dataset kind's (``deeptrack_cli.data.kinds``).
"""

from __future__ import annotations

from collections.abc import Callable

from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.data.kinds import DatasetKind, dataset_kind
from deeptrack_cli.presets import preset_config
from deeptrack_cli.runs import open_run_folder, write_config
from deeptrack_cli.train.trainer import TrainResult


def train_model(config: TrainConfig, resume: bool = False, on_decode: Callable | None = None,
                on_progress: Callable | None = None, kind: DatasetKind | None = None) -> TrainResult:
    """The whole `train` command as a library call (``kind``: the data's, where the caller asked it already)."""
    kind = kind or dataset_kind(config.data)
    config = config.resolved(kind.name)
    with kind.open(config.data) as handle:
        info = kind.info(handle)
        train_names, val_names = kind.resolve(handle, config.train_positions, config.val_positions)
        folder = open_run_folder(config.out, resume)
        network = preset_config(config.preset, len(info.classes))
        pairs = kind.decode(handle, train_names + val_names, network, config.gap_ticks, on_decode)
    write_config(folder, {"train": config.to_dict(), "dataset": kind.dataset_record(
        info, **{f"train_{kind.unit}s": train_names, f"val_{kind.unit}s": val_names})})
    held_out = pairs.subset(val_names) if val_names else None
    result = kind.fit(config, pairs.subset(train_names), held_out, info, folder, resume=resume,
                      on_progress=on_progress)
    kind.after_fit(result, held_out, info, config, folder)
    return result
