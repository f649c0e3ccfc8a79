"""Checkpoints that rebuild their model alone and load without running pickled code."""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import numpy as np
import torch

from deeptrack_cli import __version__
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.network import DeepTrackNet, ModelConfig

CHECKPOINT_FORMAT = "deeptrack-checkpoint"
CHECKPOINT_VERSION = 1


def save_checkpoint(path: Path, model: DeepTrackNet, **extra) -> None:
    """Write atomically: a kill mid-write leaves the previous file intact."""
    payload = {
        "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "package_version": __version__,
        "model_config": model.config.to_dict(), "input_size": model.config.input_size,
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()}, **extra,
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: str | Path) -> dict:
    """The checkpoint's contents, loaded with ``weights_only=True``; refuses anything else."""
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"checkpoint {path} does not exist; train one with `deeptrack train`")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        raise UserInputError(f"{path} needs pickled code to load and is refused; only load checkpoints "
                             f"made by deeptrack ({str(err).splitlines()[0][:80]})") from None
    except (RuntimeError, EOFError, OSError, ValueError):
        raise UserInputError(f"{path} is not a readable checkpoint (truncated or another format)") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise UserInputError(f"{path} is not a deeptrack checkpoint")
    return payload


def model_from_checkpoint(payload: dict) -> DeepTrackNet:
    """Rebuild the network from the checkpoint alone."""
    model = DeepTrackNet(ModelConfig.from_dict(payload["model_config"]))
    model.load_state_dict(payload["state_dict"])
    return model.eval()


def check_classes(checkpoint_classes: np.ndarray, dataset_classes: np.ndarray, model: str, data: str) -> None:
    if checkpoint_classes.shape != dataset_classes.shape or not np.allclose(checkpoint_classes, dataset_classes):
        raise UserInputError(f"the class table of {model} ({len(checkpoint_classes)} classes) differs from "
                             f"the dataset's {data} ({len(dataset_classes)} classes); use a model trained on it")
