"""Reading a pair dataset: open with a clear error, summarise, and check its layout."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.data.classes import nearest_class
from deeptrack_cli.data.layout import (
    FORMAT_NAME,
    FORMAT_VERSION,
    IMAGE_DATASETS,
    PAIR_DATASETS,
    POSITIONS_GROUP,
    TABLE_DATASETS,
    dataset_fingerprint,
    position_name,
)
from deeptrack_cli.errors import UserInputError


def open_pairs(path: str | Path) -> h5py.File:
    """Open a deeptrack dataset for reading, or raise a UserInputError saying why it is not one."""
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"dataset {path} does not exist; make one with `deeptrack collect --out {path}`")
    try:
        handle = h5py.File(path, "r")
    except OSError:
        raise UserInputError(f"{path} is not a readable HDF5 file (truncated or foreign); collect it again") from None
    if handle.attrs.get("format") != FORMAT_NAME or POSITIONS_GROUP not in handle:
        handle.close()
        raise UserInputError(f"{path} is an HDF5 file but not a deeptrack dataset (no '{FORMAT_NAME}' format)")
    if int(handle.attrs.get("format_version", -1)) > FORMAT_VERSION:
        handle.close()
        raise UserInputError(f"{path} has a newer format version; upgrade deeptrack to read it")
    return handle


@dataclass
class DatasetSummary:
    path: str
    positions: int
    pairs: int
    image_size: tuple[int, int]
    classes: np.ndarray
    histogram: np.ndarray  # (K,) pairs per class
    per_position: dict[str, np.ndarray]  # position -> (K,) pairs per class
    placements: dict[str, tuple[float, float]]
    visible_fraction: float
    seed: int
    config: dict
    fingerprint: str


def summarize(handle: h5py.File) -> DatasetSummary:
    classes = np.asarray(handle.attrs["classes"])
    group = handle[POSITIONS_GROUP]
    per_position, placements, visible, total = {}, {}, 0, 0
    for name in sorted(group):
        labels = group[name]["label"][()]
        per_position[name] = np.bincount(labels, minlength=len(classes))
        placements[name] = (float(group[name].attrs["forward_m"]), float(group[name].attrs["lateral_m"]))
        visible += int(group[name]["target_visible"][()].sum())
        total += len(labels)
    width, height = (int(v) for v in handle.attrs["image_size"])
    return DatasetSummary(
        path=handle.filename, positions=len(per_position), pairs=total, image_size=(width, height),
        classes=classes, histogram=sum(per_position.values()), per_position=per_position,
        placements=placements, visible_fraction=visible / max(total, 1), seed=int(handle.attrs["seed"]),
        config=json.loads(handle.attrs["config"]), fingerprint=dataset_fingerprint(handle),
    )


def check(handle: h5py.File) -> list[str]:
    """Every problem found in the layout and contents; empty when the file is sound."""
    problems = []
    config = json.loads(handle.attrs.get("config", "{}"))
    classes = np.asarray(handle.attrs.get("classes", np.zeros((0, 2))))
    if classes.ndim != 2 or classes.shape[1:] != (2,) or len(classes) < 2:
        return [f"class table has shape {classes.shape}, expected (K, 2) with K >= 2"]
    width, height = (int(v) for v in handle.attrs.get("image_size", (0, 0)))
    group = handle[POSITIONS_GROUP]
    expected = [position_name(i) for i in range(int(config.get("positions", len(group))))]
    missing = sorted(set(expected) - set(group))
    if missing:
        problems.append(f"missing positions: {', '.join(missing)}")
    extra = sorted(set(group) - set(expected))
    if extra:
        problems.append(f"unexpected positions: {', '.join(extra)}")
    for name in sorted(set(group) & set(expected)):
        problems += _check_position(name, group[name], classes, width, height, config)
    return problems


def _check_position(name: str, group: h5py.Group, classes: np.ndarray, width: int, height: int,
                    config: dict) -> list[str]:
    absent = [d for d in PAIR_DATASETS if d not in group]
    if absent:
        return [f"position {name}: missing datasets {', '.join(absent)}"]
    problems = []
    lengths = {d: group[d].shape[0] for d in PAIR_DATASETS}
    if len(set(lengths.values())) != 1:
        problems.append(f"position {name}: datasets of unequal length {lengths}")
    per_position = config.get("pairs", 0) // max(config.get("positions", 1), 1)
    if per_position and lengths["label"] != per_position:
        problems.append(f"position {name}: {lengths['label']} pairs, the config says {per_position}")
    for d in IMAGE_DATASETS:
        if group[d].shape[1:] != (height, width, 3) or group[d].dtype != np.uint8:
            problems.append(f"position {name}: {d} is {group[d].shape} {group[d].dtype}, "
                            f"expected (N, {height}, {width}, 3) uint8")
    for d, (shape, _dtype) in TABLE_DATASETS.items():
        if group[d].shape[1:] != shape:
            problems.append(f"position {name}: {d} has per-pair shape {group[d].shape[1:]}, expected {shape}")
    if problems:
        return problems
    labels, velocity = group["label"][()], group["velocity"][()]
    if labels.min(initial=0) < 0 or labels.max(initial=0) >= len(classes):
        problems.append(f"position {name}: labels outside 0..{len(classes) - 1}")
    elif len(labels) and not np.array_equal(labels, nearest_class(classes, velocity)):
        wrong = int((labels != nearest_class(classes, velocity)).sum())
        problems.append(f"position {name}: {wrong} labels differ from the nearest class of their velocity")
    for key in ("forward_m", "lateral_m"):
        if key not in group.attrs:
            problems.append(f"position {name}: attribute {key} missing")
    return problems
