"""Which scene a world is built in: a dataset's, a checkpoint's, or the mode's default."""

from __future__ import annotations

import json

from deeptrack_cli.configs.collect import CollectConfig, collect_config_from_dict, continuous_collect_config
from deeptrack_cli.data.dataset import open_pairs
from deeptrack_cli.data.episodes.reader import open_episodes
from deeptrack_cli.formats import CONTINUOUS, STOP_AND_GO, file_kind_name

OPENERS = {STOP_AND_GO: open_pairs, CONTINUOUS: open_episodes}  # each reader checks its file and names what is wrong
DEFAULT_SCENES = {STOP_AND_GO: CollectConfig, CONTINUOUS: continuous_collect_config}  # mode -> its scene


def scene_config(data: str | None, model: str | None, mode: str) -> CollectConfig:
    """The collection config whose scene, step and classes a world reuses.

    A dataset's (pairs or continuous), else the checkpoint's, else the default of the mode:
    the paper's scene for stop-and-go, the continuous camera and physics rate for continuous.
    """
    if data:
        with OPENERS[file_kind_name(data)](data) as handle:
            return collect_config_from_dict(json.loads(handle.attrs["config"]))
    if model:
        # torch: only when a checkpoint gives the scene
        from deeptrack_cli.model.checkpoint import DETECTOR_KIND, checkpoint_kind, load_checkpoint
        from deeptrack_cli.model.detector_checkpoint import load_detector_payload

        detector = checkpoint_kind(model) == DETECTOR_KIND
        stored = (load_detector_payload(model) if detector else load_checkpoint(model)).get("collect_config")
        if stored:
            return collect_config_from_dict(stored)
    return DEFAULT_SCENES[mode]()
