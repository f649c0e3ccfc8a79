"""Checkpoints that rebuild their model alone and load without running pickled code.

A checkpoint is a dict saved with ``torch.save``: the network's config as a plain dict, its
state dict, the class table, and whatever training adds (history, optimizer state, configs).
Loading uses ``weights_only=True``, so a file from a stranger cannot run code, and every
file that is not what it claims becomes one ``UserInputError`` naming the file and the fault.
"""

from __future__ import annotations

import hashlib
import json
import pickle
import typing
import warnings
import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import torch

from deeptrack_cli.configs.checks import kind_problem
from deeptrack_cli.configs.collect import collect_config_from_dict
from deeptrack_cli.configs.loader import config_from_dict
from deeptrack_cli.configs.train import TrainConfig
from deeptrack_cli.errors import UserInputError, one_line
from deeptrack_cli.files import atomic_path
from deeptrack_cli.model.network import (
    ACTIVATIONS,
    CLASS_LOGITS,
    FULL_ROWS,
    HEAD_SIZES,
    DeepTrackNet,
    ModelConfig,
)
from deeptrack_cli.version import __version__

CHECKPOINT_FORMAT = "deeptrack-checkpoint"
CHECKPOINT_VERSION = 1
REQUIRED_KEYS = ("model_config", "state_dict", "classes")
ENSEMBLE_KIND = "ensemble"  # "kind" of a checkpoint holding several pair networks in "members"
ENSEMBLE_KEYS = ("members", "classes")
DETECTOR_KIND = "detector"  # "kind" of a robot detector's checkpoint (model/detector_checkpoint.py)
FOLLOWER_KIND = "follower"  # "kind" of a checkpoint trained on a continuous dataset (the Follower's)
FOLLOWER_KEYS = ("gap_ticks", "collect_config", "train_config")  # what a follower checkpoint carries besides
GAP_TICKS = (1, 50)  # a follower's pair is two frames this many camera periods apart (train's --gap-ticks)
# the network's sizes a checkpoint may name: past these a file would build a network of
# gigabytes (or fail to build one) before it answered anything
MAX_INPUT_SIZE = 2048  # px
MAX_WIDTH = 16384  # channels of a convolution, units of a fully connected layer, classes


def save_checkpoint(path: Path, model: DeepTrackNet, **extra) -> None:
    """Write atomically: a kill mid-write leaves the previous file intact."""
    payload = {
        "format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "package_version": __version__,
        "model_config": model.config.to_dict(), "input_size": model.config.input_size,
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()}, **extra,
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def read_payload(path: str | Path) -> dict:
    """A deeptrack checkpoint file's dict, loaded with ``weights_only=True``, unchecked beyond its format."""
    path = Path(path)
    if path.is_dir():
        raise UserInputError(f"checkpoint {path} is a folder, not a checkpoint file; pass the .pt file in it, "
                             "e.g. a run's weights/best.pt")
    if not path.is_file():
        raise UserInputError(f"checkpoint {path} does not exist; train one with `deeptrack train`")
    try:
        with warnings.catch_warnings():  # a foreign pickle's protocol warning would be a second line
            warnings.filterwarnings("ignore", message="Detected pickle protocol", category=UserWarning)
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
    payload["_path"] = str(path)
    return payload


def checkpoint_kind(path: str | Path) -> str | None:
    """What a checkpoint holds: None (a pair network), FOLLOWER_KIND, ENSEMBLE_KIND or DETECTOR_KIND."""
    return read_payload(path).get("kind")


def load_checkpoint(path: str | Path) -> dict:
    """A network's checkpoint (a pair network, a follower or an ensemble), loaded with ``weights_only=True``
    and every field checked; refuses anything else (a robot detector: ``model.detector_checkpoint``)."""
    path = Path(path)
    payload = read_payload(path)
    if payload.get("kind") == DETECTOR_KIND:
        raise UserInputError(f"{path} is a robot detector, not a pair network or a follower; give it to "
                             "`deeptrack evaluate` or `deeptrack export`, or pass a network made by `deeptrack train` "
                             "on pairs or with --preset follower")
    required = ENSEMBLE_KEYS if payload.get("kind") == ENSEMBLE_KIND else REQUIRED_KEYS
    missing = [key for key in required if key not in payload]
    if missing:
        raise UserInputError(f"checkpoint {path} ({made_by(payload)}) lacks {', '.join(missing)}; it is damaged "
                             "or from another tool, train it again")
    check_fields(payload)
    if payload.get("kind") == ENSEMBLE_KIND:
        check_members(payload)
    else:
        check_contents(payload)
    return payload


def is_ensemble(payload: dict) -> bool:
    return payload.get("kind") == ENSEMBLE_KIND


def check_members(payload: dict) -> None:
    """An ensemble's members must each be a whole pair network on the ensemble's class table."""
    where = payload.get("_path", "the checkpoint")
    members = payload["members"]
    if not isinstance(members, list) or len(members) < 2 or not all(isinstance(m, dict) for m in members):
        raise UserInputError(f"{where}: an ensemble holds a list of at least two networks; make it again with "
                             "`deeptrack combine`")
    classes = checkpoint_classes(payload)
    for index, member in enumerate(members):
        member = {**member, "_path": f"{where} (member {index + 1})"}
        missing = [key for key in REQUIRED_KEYS if key not in member]
        if missing or member.get("kind") is not None:
            fault = ", ".join(missing) or member.get("kind")
            raise UserInputError(f"{member['_path']} is not a pair network ({fault}); make the ensemble again "
                                 "with `deeptrack combine`")
        check_fields(member)
        check_contents(member)
        own = checkpoint_classes(member)
        if own.shape != classes.shape or not np.allclose(own, classes):
            raise UserInputError(f"{member['_path']}: its class table differs from the ensemble's; make it again "
                                 "with `deeptrack combine`")
    if payload.get("collect_config") != members[0].get("collect_config"):  # the scene `track` rebuilds
        raise UserInputError(f"{where}: its collect_config differs from its first network's; make it again with "
                             "`deeptrack combine`")


def made_by(payload: dict) -> str:
    """What made the checkpoint, as far as it says: the package and version that wrote it."""
    version = payload.get("package_version")
    return f"made by deeptrack {one_line(version)[:40]}" if isinstance(version, str) else "made by an unknown tool"


def _shown(value: object) -> str:
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**20:
        return f"a {len(str(abs(value)))}-digit number"
    return one_line(repr(value))[:60]


def _refuse(payload: dict, field: str, value: object, expected: str) -> None:
    shown = "missing" if value is _MISSING else f"{_shown(value)}"
    _refused(payload, f"{field} is {shown}, expected {expected}")


def _refused(payload: dict, fault: str) -> None:
    where = payload.get("_path", "the checkpoint")
    raise UserInputError(f"{where} ({made_by(payload)}): {fault}; it is damaged or from another tool, train it "
                         "again with `deeptrack train`")


_MISSING = object()


def _whole(value: object, low: int, high: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and low <= value <= high


def check_fields(payload: dict) -> None:
    """Every field a checkpoint's readers take, checked for presence, kind and range before any is used.

    What rebuilds the network (``model_config``, ``state_dict``, ``classes``, ``collect_config``) is
    checked by ``check_contents``; this checks the rest, and what a follower must carry besides
    (``gap_ticks``, its ``collect_config`` with the camera rate, its ``train_config``). Each fault is
    one ``UserInputError`` (a ``ValueError``) naming the field and what made the file.
    """
    version = payload.get("version", _MISSING)
    if not _whole(version, 1, CHECKPOINT_VERSION):
        _refuse(payload, "version", version, f"a whole number from 1 to {CHECKPOINT_VERSION}")
    for field in ("package_version", "preset", "dataset_fingerprint"):
        value = payload.get(field)
        if value is not None and not isinstance(value, str):
            _refuse(payload, field, value, "a string (or none)")
    kind = payload.get("kind")
    if kind not in (None, FOLLOWER_KIND, ENSEMBLE_KIND, DETECTOR_KIND):
        _refuse(payload, "kind", kind, f"none (a pair network), {FOLLOWER_KIND!r}, {ENSEMBLE_KIND!r} or "
                f"{DETECTOR_KIND!r}")
    if kind == FOLLOWER_KIND:
        for field in FOLLOWER_KEYS:
            if field not in payload or payload[field] is None:
                _refuse(payload, field, _MISSING, f"it in a {FOLLOWER_KIND} checkpoint")
    if "gap_ticks" in payload and not _whole(payload["gap_ticks"], *GAP_TICKS):
        _refuse(payload, "gap_ticks", payload["gap_ticks"], f"a whole number of camera periods from {GAP_TICKS[0]} "
                f"to {GAP_TICKS[1]}")
    for field in ("collect_config", "train_config"):
        value = payload.get(field)
        if value is not None and not isinstance(value, dict):
            _refuse(payload, field, value, "a table of settings (a dict)")
    if payload.get("train_config") is not None:
        try:
            config_from_dict(TrainConfig, payload["train_config"], "train_config")
        except UserInputError as err:
            fault = _first_line(err).removeprefix("train_config: ").split("; ")[0][:120]
            _refused(payload, f"train_config is not train's settings ({fault})")
    if "epoch" in payload and not _whole(payload["epoch"], 0, 10**9):
        _refuse(payload, "epoch", payload["epoch"], "a whole number of epochs, 0 or more")
    if "history" in payload and not isinstance(payload["history"], list):
        _refuse(payload, "history", payload["history"], "a list of epochs")
    if "input_size" in payload and not _whole(payload["input_size"], 1, MAX_INPUT_SIZE):
        _refuse(payload, "input_size", payload["input_size"], f"a whole number of px from 1 to {MAX_INPUT_SIZE}")
    files = payload.get("member_files")
    if files is not None and not (isinstance(files, list) and all(isinstance(f, str) for f in files)):
        _refuse(payload, "member_files", files, "a list of file names")


def _fitting_config(payload: dict, where: str) -> ModelConfig:
    """The checkpoint's network config, once its weights' names and shapes are known to fit it."""
    config = _model_config(payload)
    where = f"{where} ({made_by(payload)})"
    problems = _weight_problems(payload["state_dict"], config)
    if problems:
        raise UserInputError(f"{where}: its weights do not fit its model_config ({problems}); train it again")
    return config


def check_contents(payload: dict) -> ModelConfig:
    """Refuse a checkpoint whose parts do not fit together, before any work is done with it.

    The network is built on the meta device (no memory, no time) to compare the weights'
    names and shapes; the class table must have a row per output, and a stored collect
    config (the closed loop rebuilds its scene from it) must build and agree with the table.
    """
    config = _fitting_config(payload, payload.get("_path", "the checkpoint"))
    where = f"{payload.get('_path', 'the checkpoint')} ({made_by(payload)})"
    if payload.get("input_size", config.input_size) != config.input_size:
        _refuse(payload, "input_size", payload["input_size"], f"model_config's input_size ({config.input_size})")
    classes = checkpoint_classes(payload)
    if len(classes) != config.num_classes:
        raise UserInputError(f"{where}: its class table has {len(classes)} rows but the network {config.num_classes} "
                             "outputs; train it again")
    stored = payload.get("collect_config")
    if stored is not None:
        try:
            collect = collect_config_from_dict(stored)
        except (ValueError, TypeError, KeyError, AttributeError) as err:  # UserInputError is a ValueError
            raise UserInputError(f"{where}: its collect_config does not describe a collection "
                                 f"({_first_line(err)}); train it again") from None
        scene = np.asarray(collect.classes, dtype=np.float64)
        if scene.shape != classes.shape or not np.allclose(scene, classes):
            raise UserInputError(f"{where}: its class table differs from that of its collect_config; train it again")
    return config


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0][:160] if text else type(err).__name__


def _model_config(payload: dict) -> ModelConfig:
    """The checkpoint's ModelConfig, checked to build a network (on the meta device)."""
    where = payload.get("_path", "the checkpoint")
    try:
        _check_model_fields(payload["model_config"])
        config = ModelConfig.from_dict(payload["model_config"])
        with torch.device("meta"):
            DeepTrackNet(config)
    except (TypeError, KeyError, ValueError, RuntimeError, AttributeError, OverflowError) as err:
        raise UserInputError(f"{where} ({made_by(payload)}): its model_config does not build a network "
                             f"({_first_line(err)}); train it again") from None
    return config


def _model_ranges() -> dict[str, tuple[float, float]]:
    """The range of each number of ModelConfig a checkpoint may hold (the rest are DeepTrackNet's checks)."""
    return {"input_size": (1, MAX_INPUT_SIZE), "num_classes": (2, MAX_WIDTH),
            "branch_channels": (1, MAX_WIDTH), "merge_channels": (1, MAX_WIDTH), "fc_hidden": (1, MAX_WIDTH),
            "dropout": (0.0, 1.0), "window": (0.0, 1.0), "window_fit": (0.0, 20.0), "hint_hfov_deg": (1.0, 179.0)}


def _check_model_fields(data: object) -> None:
    """Each field of a stored model_config of its kind and in its range; a ValueError naming it."""
    if not isinstance(data, dict):
        raise ValueError(f"a table of the network's settings, not a {type(data).__name__}")
    hints = typing.get_type_hints(ModelConfig)
    ranges = _model_ranges()
    for name, value in data.items():
        if name not in hints:
            continue  # an unknown field: ModelConfig.from_dict names it
        wanted = kind_problem(value, hints[name])
        if wanted:
            raise ValueError(f"model_config.{name} is {_shown(value)}, expected {wanted}")
        if name in ranges:
            low, high = ranges[name]
            numbers = value if isinstance(value, tuple | list) else (value,)
            if not all(low <= x <= high for x in numbers):
                raise ValueError(f"model_config.{name} is {_shown(value)}, outside {low}..{high}")
    rows = data.get("input_rows", FULL_ROWS)
    if not 0.0 <= rows[0] < rows[1] <= 1.0:
        raise ValueError(f"model_config.input_rows is {_shown(rows)}, not a band of the frame (0 <= top < bottom <= 1)")
    if data.get("activation", "relu") not in ACTIVATIONS:
        raise ValueError(f"model_config.activation is {_shown(data['activation'])}, not one of "
                         f"{', '.join(ACTIVATIONS)}")
    unknown = [head for head in data.get("heads", (CLASS_LOGITS,)) if head not in (CLASS_LOGITS, *HEAD_SIZES)]
    if unknown or not data.get("heads", (CLASS_LOGITS,)):
        raise ValueError(f"model_config.heads is {_shown(data['heads'])}, expected some of "
                         f"{', '.join((CLASS_LOGITS, *HEAD_SIZES))}")


def _weight_problems(state: object, config: ModelConfig) -> str:
    """What keeps ``state`` from loading into the network of ``config``; empty when it fits."""
    if not isinstance(state, Mapping):
        return f"the state_dict is a {type(state).__name__}, not a table of weights"
    with torch.device("meta"):
        expected = DeepTrackNet(config).state_dict()
    missing = [k for k in expected if k not in state]
    unexpected = [str(k) for k in state if k not in expected]
    reshaped = [k for k in expected if k in state and (not isinstance(state[k], torch.Tensor)
                                                        or tuple(state[k].shape) != tuple(expected[k].shape))]
    parts = []
    if missing:
        parts.append(f"{len(missing)} missing, e.g. {missing[0]}")
    if unexpected:
        parts.append(f"{len(unexpected)} unexpected, e.g. {unexpected[0]}")
    if reshaped:
        k = reshaped[0]
        got = tuple(state[k].shape) if isinstance(state[k], torch.Tensor) else type(state[k]).__name__
        parts.append(f"{len(reshaped)} of another shape, e.g. {k} {got} where the network has "
                     f"{tuple(expected[k].shape)}")
    return "; ".join(parts)


def model_from_checkpoint(payload: dict) -> DeepTrackNet:
    """Rebuild the network from the checkpoint alone."""
    where = payload.get("_path", "the checkpoint")
    if is_ensemble(payload):
        raise UserInputError(f"{where} holds {len(payload['members'])} networks averaged (`deeptrack combine`); "
                             "this takes one network: pass one of the checkpoints it was made of")
    config = _fitting_config(payload, where)
    model = DeepTrackNet(config)
    try:
        model.load_state_dict(payload["state_dict"])
    except (RuntimeError, TypeError, AttributeError, ValueError) as err:
        raise UserInputError(f"{where}: its weights do not load ({_first_line(err)}); train it again") from None
    return model.eval()


def models_from_checkpoint(payload: dict) -> list[DeepTrackNet]:
    """Every network of the checkpoint: an ensemble's members, or the one network."""
    if not is_ensemble(payload):
        return [model_from_checkpoint(payload)]
    where = payload.get("_path", "the checkpoint")
    return [model_from_checkpoint({**member, "_path": f"{where} (member {index + 1})"})
            for index, member in enumerate(payload["members"])]


def checkpoint_classes(payload: dict) -> np.ndarray:
    """The class table the checkpoint was trained on, (K, 2)."""
    where = payload.get("_path", "the checkpoint")
    try:
        classes = np.asarray(payload["classes"], dtype=np.float64)
    except (TypeError, ValueError, RuntimeError):
        raise UserInputError(f"{where}: its class table is not a table of numbers; train it again") from None
    if classes.ndim != 2 or classes.shape[1] != 2 or len(classes) < 2:
        raise UserInputError(f"{where}: class table has shape {classes.shape}, expected (K, 2) with K >= 2; "
                             "train it again")
    if not np.all(np.isfinite(classes)):
        raise UserInputError(f"{where}: its class table holds a value that is not a finite number; train it again")
    return classes


def check_classes(checkpoint_classes: np.ndarray, dataset_classes: np.ndarray, model: str, data: str) -> None:
    if checkpoint_classes.shape != dataset_classes.shape or not np.allclose(checkpoint_classes, dataset_classes):
        raise UserInputError(f"the class table of {model} ({len(checkpoint_classes)} classes) differs from "
                             f"the dataset's {data} ({len(dataset_classes)} classes); use a model trained on it")


TRAINING_STATE = ("optimizer", "scheduler")  # what only resuming needs
ANSWER_KEYS = ("model_config", "state_dict", "classes", "collect_config", "kind", "gap_ticks")  # what sets answers


def model_digest(path: str | Path) -> str:
    """A sha256 of what decides the model's answers: network config, weights, classes, scene.

    History, paths, versions and optimizer state are left out, so a stage that uses the model
    (tracking in `deeptrack reproduce`) reruns when the model changed, not when it was saved again.
    """
    payload = load_checkpoint(path)
    digest = hashlib.sha256()
    for part in payload["members"] if is_ensemble(payload) else [payload]:
        for key in ANSWER_KEYS:
            digest.update(key.encode())
            _feed(digest, part.get(key))
    return digest.hexdigest()


def _feed(digest, value) -> None:
    """Hash a checkpoint value: tensors by dtype, shape and bytes, containers in key order."""
    if isinstance(value, torch.Tensor):
        tensor = value.detach().cpu().contiguous()
        digest.update(f"{tensor.dtype}{tuple(tensor.shape)}".encode())
        digest.update(tensor.reshape(-1).view(torch.uint8).numpy().tobytes())
    elif isinstance(value, Mapping):
        for key in sorted(value, key=str):
            digest.update(str(key).encode())
            _feed(digest, value[key])
    elif isinstance(value, (list, tuple)):
        digest.update(f"[{len(value)}".encode())
        for item in value:
            _feed(digest, item)
    else:
        digest.update(json.dumps(value, sort_keys=True, default=str).encode())


def _released(payload: dict) -> dict:
    return {key: value for key, value in payload.items() if key not in TRAINING_STATE and not key.startswith("_")}


def write_ensemble(sources: list[str | Path], destination: str | Path) -> Path:
    """One checkpoint of several pair networks whose answers are averaged (``model/ensemble.py``).

    Each member is kept as its release (weights, config, history, what it was trained on), so the
    ensemble still says what made every part; all must answer the same class table.
    """
    if len(sources) < 2:
        raise UserInputError(f"an ensemble needs at least two checkpoints, got {len(sources)}; pass them "
                             "comma-separated, e.g. --models runs/a/weights/last.pt,runs/b/weights/last.pt")
    loaded = [load_checkpoint(source) for source in sources]
    for source, payload in zip(sources, loaded, strict=True):
        if payload.get("kind") is not None:
            raise UserInputError(f"{source} is a {payload['kind']} checkpoint; an ensemble is made of pair networks "
                                 "(`deeptrack train` on a stop-and-go dataset)")
    classes = checkpoint_classes(loaded[0])
    for source, payload in zip(sources[1:], loaded[1:], strict=True):
        other = checkpoint_classes(payload)
        if other.shape != classes.shape or not np.allclose(other, classes):
            raise UserInputError(f"{source} answers other classes than {sources[0]} ({len(other)} against "
                                 f"{len(classes)}); combine networks trained on the same class table")
    fingerprints = {p.get("dataset_fingerprint") for p in loaded}
    payload = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, "package_version": __version__,
               "kind": ENSEMBLE_KIND, "classes": classes.tolist(), "members": [_released(p) for p in loaded],
               "member_files": [str(source) for source in sources],
               "dataset_fingerprint": fingerprints.pop() if len(fingerprints) == 1 else None}
    if loaded[0].get("collect_config") is not None:
        payload["collect_config"] = loaded[0]["collect_config"]  # the scene the closed loop rebuilds
    destination = Path(destination)
    with atomic_path(destination) as tmp:
        torch.save(payload, tmp)
    return destination


def write_release(source: str | Path, destination: str | Path) -> Path:
    """A checkpoint without its optimizer state: what rebuilds, evaluates and traces the model.

    The history, configs, dataset fingerprint and package version stay, so the released file
    still says what made it; the optimizer's moments (twice the weights for AdamW) go.
    """
    payload = _released(load_checkpoint(source))
    destination = Path(destination)
    with atomic_path(destination) as tmp:
        torch.save(payload, tmp)
    return destination
