"""Checkpoints that rebuild their model alone and load without running pickled code.

A checkpoint is a dict saved with ``torch.save``: the network's config as a plain dict, its
state dict, the class table, and whatever training adds (history, optimizer state, configs).
Loading uses ``weights_only=True``, so a file from a stranger cannot run code, and every
file that is not what it claims becomes one ``UserInputError`` naming the file and the fault.
"""

from __future__ import annotations

import os
import pickle
import zipfile
from pathlib import Path

import numpy as np
import torch

from deeptrack_cli import __version__
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.network import DeepTrackNet, ModelConfig

CHECKPOINT_FORMAT = "deeptrack-checkpoint"
CHECKPOINT_VERSION = 1
REQUIRED_KEYS = ("model_config", "state_dict", "classes")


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
        if "Unsupported global" in str(err) or "GLOBAL" in str(err):
            raise UserInputError(f"{path} needs pickled code to load and is refused; only load checkpoints "
                                 "made by deeptrack") from None
        raise UserInputError(f"{path} is not a checkpoint (not a torch file); pass a .pt made by "
                             "`deeptrack train`") from None
    except (RuntimeError, EOFError, OSError, ValueError, IndexError, KeyError, TypeError, AttributeError,
            UnicodeDecodeError, zipfile.BadZipFile, MemoryError):
        raise UserInputError(f"{path} is not a readable checkpoint (truncated or another format); pass a .pt "
                             "made by `deeptrack train`") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise UserInputError(f"{path} is a torch file but not a deeptrack checkpoint; pass a .pt made by "
                             "`deeptrack train`")
    missing = [key for key in REQUIRED_KEYS if key not in payload]
    if missing:
        raise UserInputError(f"checkpoint {path} lacks {', '.join(missing)}; it is damaged or from another "
                             "tool, train it again")
    payload["_path"] = str(path)
    return payload


def model_from_checkpoint(payload: dict) -> DeepTrackNet:
    """Rebuild the network from the checkpoint alone."""
    where = payload.get("_path", "the checkpoint")
    try:
        model = DeepTrackNet(ModelConfig.from_dict(payload["model_config"]))
    except (TypeError, KeyError, ValueError) as err:
        raise UserInputError(f"{where}: its model_config does not build a network ({err}); train it again") from None
    try:
        model.load_state_dict(payload["state_dict"])
    except (RuntimeError, TypeError, AttributeError) as err:
        first = str(err).splitlines()[0][:120]
        raise UserInputError(f"{where}: its weights do not fit its model_config ({first}); train it again") from None
    return model.eval()


def checkpoint_classes(payload: dict) -> np.ndarray:
    """The class table the checkpoint was trained on, (K, 2)."""
    classes = np.asarray(payload["classes"], dtype=np.float64)
    if classes.ndim != 2 or classes.shape[1] != 2:
        raise UserInputError(f"{payload.get('_path', 'the checkpoint')}: class table has shape {classes.shape}, "
                             "expected (K, 2); train it again")
    return classes


def check_classes(checkpoint_classes: np.ndarray, dataset_classes: np.ndarray, model: str, data: str) -> None:
    if checkpoint_classes.shape != dataset_classes.shape or not np.allclose(checkpoint_classes, dataset_classes):
        raise UserInputError(f"the class table of {model} ({len(checkpoint_classes)} classes) differs from "
                             f"the dataset's {data} ({len(dataset_classes)} classes); use a model trained on it")
