"""Which scene a world is built in: a dataset's, a checkpoint's, or the mode's default."""

from __future__ import annotations

import json

from deeptrack_cli.configs.collect import CollectConfig, collect_config_from_dict, continuous_collect_config


def scene_config(data: str | None, model: str | None, mode: str) -> CollectConfig:
    """The collection config whose scene, step and classes a world reuses.

    A dataset's (pairs or continuous), else the checkpoint's, else the default of the mode:
    the paper's scene for stop-and-go, the continuous camera and physics rate for continuous.
    """
    if data:
        from deeptrack_cli.train.kinds import dataset_kind  # its reader checks the file and names what is wrong

        with dataset_kind(data).open(data) as handle:
            return collect_config_from_dict(json.loads(handle.attrs["config"]))
    if model:
        from deeptrack_cli.model.checkpoint import load_checkpoint

        stored = load_checkpoint(model).get("collect_config")
        if stored:
            return collect_config_from_dict(stored)
    return continuous_collect_config() if mode == "continuous" else CollectConfig()
