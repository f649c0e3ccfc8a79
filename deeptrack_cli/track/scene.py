"""Which scene a world is built in: a dataset's, a checkpoint's, or the mode's default."""

from __future__ import annotations

import json

from deeptrack_cli.configs.collect import CollectConfig, collect_config_from_dict
from deeptrack_cli.data.collect import open_dataset, recording


def scene_config(data: str | None, model: str | None, mode: str) -> CollectConfig:
    """The collection config whose scene, step and classes a world reuses.

    A dataset's (pairs or continuous), else the checkpoint's, else the default of the mode:
    the paper's scene for stop-and-go, the continuous camera and physics rate for continuous.
    """
    if data:
        with open_dataset(data) as handle:
            return collect_config_from_dict(json.loads(handle.attrs["config"]))
    if model:
        # torch: only when a checkpoint gives the scene
        from deeptrack_cli.model.checkpoint import DETECTOR_KIND, checkpoint_kind, load_checkpoint
        from deeptrack_cli.model.detector_checkpoint import load_detector_payload

        detector = checkpoint_kind(model) == DETECTOR_KIND
        stored = (load_detector_payload(model) if detector else load_checkpoint(model)).get("collect_config")
        if stored:
            return collect_config_from_dict(stored)
    return recording(mode).default_scene()
