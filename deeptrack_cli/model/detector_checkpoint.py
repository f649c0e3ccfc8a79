"""A robot detector's checkpoint: its config, its weights and what trained it, loaded without running code.

Read as every checkpoint is (``model.checkpoint.read_payload``: ``weights_only=True``); the
config must build a detector (on the meta device first) whose weights' names and shapes are the
file's, so a damaged or foreign file is one ``UserInputError`` before any work is done with it.
"""

from __future__ import annotations

from pathlib import Path

import torch

from deeptrack_cli.configs.detector import DetectorConfig
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.files import atomic_path
from deeptrack_cli.model.checkpoint import (
    CHECKPOINT_FORMAT,
    CHECKPOINT_VERSION,
    DETECTOR_KIND,
    check_fields,
    made_by,
    read_payload,
)
from deeptrack_cli.model.detector import RobotDetector
from deeptrack_cli.version import __version__

DETECTOR_KEYS = ("detector_config", "state_dict")


def save_detector(path: Path, model: RobotDetector, **extra) -> None:
    """Write atomically: a kill mid-write leaves the previous file intact."""
    payload = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "package_version": __version__,
               "kind": DETECTOR_KIND, "detector_config": model.config.to_dict(),
               "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()}, **extra}
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def load_detector_payload(path: str | Path) -> dict:
    """A detector checkpoint's contents, every part checked to fit; any other checkpoint is refused."""
    payload = read_payload(path)
    if payload.get("kind") != DETECTOR_KIND:
        what = {None: "a pair network", "follower": "a follower", "ensemble": "an ensemble of pair networks"}.get(
            payload.get("kind"), "another kind of checkpoint")
        raise UserInputError(f"{path} is {what}, not a robot detector; give a detector trained with "
                             "`deeptrack train --preset detector` (e.g. models/detector.pt)")
    missing = [key for key in DETECTOR_KEYS if key not in payload]
    if missing:
        raise UserInputError(f"checkpoint {path} ({made_by(payload)}) lacks {', '.join(missing)}; it is damaged, "
                             "train it again")
    check_fields(payload)
    _fitting_detector(payload)
    return payload


def detector_config_of(payload: dict) -> DetectorConfig:
    where = f"{payload.get('_path', 'the checkpoint')} ({made_by(payload)})"
    data = payload["detector_config"]
    if not isinstance(data, dict):
        raise UserInputError(f"{where}: its detector_config is not a table of settings; train it again")
    try:
        return DetectorConfig.from_dict(data)
    except (TypeError, ValueError, KeyError) as err:
        raise UserInputError(f"{where}: its detector_config does not build a detector "
                             f"({str(err).splitlines()[0][:160]}); train it again") from None


def _fitting_detector(payload: dict) -> DetectorConfig:
    config = detector_config_of(payload)
    with torch.device("meta"):
        wanted = RobotDetector(config).state_dict()
    state = payload["state_dict"]
    where = f"{payload.get('_path', 'the checkpoint')} ({made_by(payload)})"
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise UserInputError(f"{where}: its state_dict is not a table of tensors; train it again")
    wrong = sorted(set(wanted) ^ set(state)) or [k for k in wanted if tuple(wanted[k].shape) != tuple(state[k].shape)]
    if wrong:
        raise UserInputError(f"{where}: its weights do not fit its detector_config ({wrong[0]}); train it again")
    return config


def load_detector(path: str | Path) -> tuple[RobotDetector, dict]:
    """The detector, in eval mode on the CPU, and its checkpoint's contents."""
    payload = load_detector_payload(path)
    model = RobotDetector(detector_config_of(payload))
    model.load_state_dict(payload["state_dict"])
    return model.eval(), payload
