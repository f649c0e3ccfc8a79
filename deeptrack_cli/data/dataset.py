"""Reading a stop-and-go dataset: open with a clear error, summarise, check its layout, and a gallery of its classes."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.configs.collect import collect_config_from_dict
from deeptrack_cli.data.layout import (
    FORMAT_NAME,
    FORMAT_VERSION,
    IMAGE_DATASETS,
    PAIR_DATASETS,
    PAIR_LABELS,
    POSITIONS_GROUP,
    TABLE_DATASETS,
    dataset_fingerprint,
    has_pair_labels,
    position_name,
)
from deeptrack_cli.data.robot_labels import label_problems, label_summary
from deeptrack_cli.domain.classes import mislabelled, nearest_class
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.streams import stream
from deeptrack_cli.viz.gallery import pair_tile, tile_grid

REPAIR = "collect it again with `deeptrack collect`"
READ_ERRORS = (OSError, KeyError, RuntimeError, ValueError, TypeError, AttributeError)


def open_pairs(path: str | Path) -> h5py.File:
    """Open a deeptrack dataset for reading, or raise a UserInputError saying why it is not one.

    Beyond the format, what every reader relies on is checked here (``structure_problems``):
    a parseable config, the class table, the image size, and every position's datasets with
    equal lengths, the right per-pair shapes and labels of the class table. What only
    ``info --check`` judges (labels against velocities, missing positions) is left to ``check``.
    """
    path = Path(path)
    if path.is_dir():
        raise UserInputError(f"dataset {path} is a folder; pass the .h5 file made by `deeptrack collect`")
    if not path.is_file():
        raise UserInputError(f"dataset {path} does not exist; make one with `deeptrack collect --out {path}`")
    try:
        handle = h5py.File(path, "r")
    except (OSError, ValueError) as err:
        raise UserInputError(f"{path} is not a readable HDF5 file (truncated or foreign: {_reason(err)}); "
                             f"{REPAIR}") from None
    try:
        _check_opened(handle, path)
    except READ_ERRORS as err:
        handle.close()
        if isinstance(err, UserInputError):
            raise
        raise UserInputError(f"{path} is a damaged HDF5 file ({_reason(err)}); {REPAIR}") from None
    except BaseException:
        handle.close()
        raise
    return handle


def _check_opened(handle: h5py.File, path: Path) -> None:
    if handle.attrs.get("format") != FORMAT_NAME or not isinstance(handle.get(POSITIONS_GROUP), h5py.Group):
        raise UserInputError(f"{path} is an HDF5 file but not a deeptrack dataset (no '{FORMAT_NAME}' format)")
    version = handle.attrs.get("format_version", -1)
    if not _is_integer(version):
        raise UserInputError(f"{path}: its format_version attribute is {version!r}, not a number; {REPAIR}")
    if int(version) > FORMAT_VERSION:
        raise UserInputError(f"{path} has a newer format version; upgrade deeptrack to read it")
    problems = structure_problems(handle)
    if problems:
        more = f" (and {len(problems) - 1} more problems)" if len(problems) > 1 else ""
        raise UserInputError(f"{path} is a damaged deeptrack dataset: {problems[0]}{more}; {REPAIR}")


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0][:160] if text else type(err).__name__


def _reason(err: BaseException) -> str:
    """The short part of an h5py error: 'Unable to open file (file signature not found)' -> the parenthesis."""
    text = _first_line(err)
    if text.endswith(")") and "(" in text:
        text = text[text.rindex("(") + 1:-1]
    return text[:120]


def root_config(handle: h5py.File) -> dict:
    """The collect config stored in the root ``config`` attribute; ValueError when it is not one."""
    if "config" not in handle.attrs:
        raise ValueError("the config attribute is missing")
    text = handle.attrs["config"]
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    if not isinstance(text, str):
        raise ValueError("the config attribute is not a JSON text")
    try:
        config = json.loads(text)
    except (ValueError, RecursionError):
        raise ValueError("the config attribute is not valid JSON") from None
    if not isinstance(config, dict):
        raise ValueError("the config attribute is not a JSON object")
    return config


def structure_problems(handle: h5py.File) -> list[str]:
    """What every reader relies on, as problems (empty when sound); never raises."""
    try:
        return _structure_problems(handle)
    except READ_ERRORS as err:
        return [f"it cannot be read ({_reason(err)})"]


def _structure_problems(handle: h5py.File) -> list[str]:
    problems, collect = [], None
    try:
        config = root_config(handle)
    except ValueError as err:
        problems.append(str(err))
    else:
        try:
            collect = collect_config_from_dict(config)
        except (ValueError, TypeError, KeyError, AttributeError) as err:  # UserInputError is a ValueError
            problems.append(f"the config attribute does not describe a collection ({_first_line(err)})")
    for key in ("classes", "image_size", "seed"):
        if key not in handle.attrs:
            problems.append(f"the {key} attribute is missing")
    classes = _class_table(handle.attrs["classes"], problems) if "classes" in handle.attrs else None
    if collect is not None and classes is not None:  # training reads the attribute, the closed loop the config
        scene = np.asarray(collect.classes, dtype=np.float64)
        if scene.shape != classes.shape or not np.allclose(scene, classes):
            problems.append("the classes attribute differs from the class table of the config attribute")
    size = _image_size(handle.attrs["image_size"], problems) if "image_size" in handle.attrs else None
    if "seed" in handle.attrs and not _is_integer(handle.attrs["seed"]):
        problems.append(f"the seed attribute is {handle.attrs['seed']!r}, not an integer")
    group = handle.get(POSITIONS_GROUP)
    if not isinstance(group, h5py.Group) or not len(group):
        return problems + [f"the '{POSITIONS_GROUP}' group holds no positions"]
    for name in sorted(group):
        problems += _position_structure(name, group[name], classes, size)
    return problems


def _is_integer(value) -> bool:
    return isinstance(value, (int, np.integer)) or (np.ndim(value) == 0 and np.asarray(value).dtype.kind in "iu")


def _class_table(value, problems: list[str]) -> np.ndarray | None:
    try:
        classes = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        problems.append("the classes attribute is not a numeric table")
        return None
    if classes.ndim != 2 or classes.shape[1] != 2 or len(classes) < 2:
        problems.append(f"the classes attribute has shape {classes.shape}, expected (K, 2) with K >= 2")
        return None
    if not np.all(np.isfinite(classes)):
        problems.append("the classes attribute holds a value that is not a finite number")
        return None
    return classes


def _image_size(value, problems: list[str]) -> tuple[int, int] | None:
    size = np.asarray(value)
    if size.shape != (2,) or size.dtype.kind not in "iu" or (size < 1).any():
        problems.append(f"the image_size attribute is {value!r}, expected [width, height]")
        return None
    return int(size[0]), int(size[1])


def _position_structure(name: str, group, classes: np.ndarray | None, size: tuple[int, int] | None) -> list[str]:
    if not isinstance(group, h5py.Group):
        return [f"position {name} is not a group"]
    absent = [d for d in PAIR_DATASETS if not isinstance(group.get(d), h5py.Dataset)]
    if absent:
        return [f"position {name} lacks the datasets {', '.join(absent)}"]
    problems = []
    if any(group[d].ndim == 0 for d in PAIR_DATASETS):
        return [f"position {name} has a scalar where a dataset per pair belongs"]
    lengths = {d: group[d].shape[0] for d in PAIR_DATASETS}
    if len(set(lengths.values())) != 1:
        common = max(set(lengths.values()), key=list(lengths.values()).count)
        odd = ", ".join(f"{d} has {n}" for d, n in lengths.items() if n != common)
        problems.append(f"position {name} has datasets of unequal lengths: {odd} pairs, the others {common}")
    for d in IMAGE_DATASETS:
        expected = (size[1], size[0], 3) if size else (*group[d].shape[1:3], 3)
        if group[d].ndim != 4 or group[d].shape[1:] != expected or group[d].dtype != np.uint8:
            want = f"(N, {size[1]}, {size[0]}, 3)" if size else "(N, H, W, 3)"
            problems.append(f"position {name}: {d} is {group[d].shape} {group[d].dtype}, expected {want} uint8")
    for d, (shape, dtype) in TABLE_DATASETS.items():
        kind = np.dtype(dtype).kind
        kinds = "iu" if kind in "iu" else ("biu" if kind == "b" else "fiu")
        if group[d].shape[1:] != shape or group[d].dtype.kind not in kinds:
            want = "(N" + "".join(f", {n}" for n in shape) + ")"
            problems.append(f"position {name}: {d} is {group[d].shape} {group[d].dtype}, expected {want} {dtype}")
    problems = problems or _label_structure(name, group)
    if problems or classes is None:
        return problems
    labels = group["label"][()]
    if len(labels) and (labels.min() < 0 or labels.max() >= len(classes)):
        problems.append(f"position {name} has labels outside 0..{len(classes) - 1} (the class table's rows)")
    return problems


def _label_structure(name: str, group: h5py.Group) -> list[str]:
    """Both frames' robot labels of a position, where it keeps them: a count per pair, as many rows as they say."""
    pairs = group["label"].shape[0]
    return [problem for labels, counts in PAIR_LABELS
            for problem in label_problems(f"position {name}", group, labels, counts, pairs)]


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
    robot_labels: dict | None = None  # pair_label_summary: None for a file collected before labels were kept


def pair_label_summary(group: h5py.Group) -> dict[str, float] | None:
    """How many robots the positions' labels hold over both frames of every pair (``label_summary``) and in how
    many positions; None when no position keeps labels."""
    labelled = [position for position in group.values() if has_pair_labels(position)]
    if not labelled:
        return None
    tables = [(position[labels][()], position[counts][()]) for position in labelled for labels, counts in PAIR_LABELS]
    rows = np.concatenate([rows for rows, _ in tables])
    counts = np.concatenate([counts for _, counts in tables])
    return {"positions": len(labelled), **label_summary(rows, counts)}


def summarize(handle: h5py.File) -> DatasetSummary:
    """The figures `deeptrack info` prints, of a file opened with ``open_pairs``."""
    classes = np.asarray(handle.attrs["classes"])
    group = handle[POSITIONS_GROUP]
    per_position, placements, visible, total = {}, {}, 0, 0
    for name in sorted(group):
        labels = group[name]["label"][()]
        per_position[name] = np.bincount(labels, minlength=len(classes))
        attrs = group[name].attrs  # a missing placement is for `info --check` to report, not to crash on
        placements[name] = (float(attrs.get("forward_m", np.nan)), float(attrs.get("lateral_m", np.nan)))
        visible += int(group[name]["target_visible"][()].sum())
        total += len(labels)
    width, height = (int(v) for v in handle.attrs["image_size"])
    return DatasetSummary(
        path=handle.filename, positions=len(per_position), pairs=total, image_size=(width, height),
        classes=classes, histogram=sum(per_position.values()), per_position=per_position,
        placements=placements, visible_fraction=visible / max(total, 1), seed=int(handle.attrs["seed"]),
        config=root_config(handle), fingerprint=dataset_fingerprint(handle), robot_labels=pair_label_summary(group),
    )


def check(handle: h5py.File) -> list[str]:
    """Every problem found in the layout and contents; empty when the file is sound. Never raises."""
    problems = structure_problems(handle)
    if problems:
        return problems
    try:
        return _content_problems(handle)
    except READ_ERRORS as err:
        return [f"it cannot be read ({_reason(err)})"]


def _content_problems(handle: h5py.File) -> list[str]:
    problems = []
    config = root_config(handle)
    classes = np.asarray(handle.attrs["classes"], dtype=np.float64)
    group = handle[POSITIONS_GROUP]
    expected = [position_name(i) for i in range(int(config.get("positions", len(group))))]
    missing = sorted(set(expected) - set(group))
    if missing:
        problems.append(f"missing positions: {', '.join(missing)}")
    extra = sorted(set(group) - set(expected))
    if extra:
        problems.append(f"unexpected positions: {', '.join(extra)}")
    for name in sorted(set(group) & set(expected)):
        problems += _check_position(name, group[name], classes, config)
    return problems


def _check_position(name: str, group: h5py.Group, classes: np.ndarray, config: dict) -> list[str]:
    """Content of a position whose layout ``structure_problems`` found sound."""
    problems = []
    count = group["label"].shape[0]
    per_position = config.get("pairs", 0) // max(config.get("positions", 1), 1)
    if per_position and count != per_position:
        problems.append(f"position {name}: {count} pairs, the config says {per_position}")
    labels, velocity = group["label"][()], group["velocity"][()]
    wrong = mislabelled(classes, velocity, labels)
    if len(wrong):
        first = int(wrong[0])
        nearest = int(nearest_class(classes, velocity[first])[0])
        problems.append(f"position {name}: {len(wrong)} of {len(labels)} labels differ from the nearest class of "
                        f"their velocity (pair {first}: label {int(labels[first])}, nearest {nearest})")
    for key in ("forward_m", "lateral_m"):
        if key not in group.attrs:
            problems.append(f"position {name}: attribute {key} missing")
    return problems


def class_gallery(handle: h5py.File, per_class: int = 2, seed: int = 0) -> np.ndarray:
    """``per_class`` random pairs of every class, one row per class."""
    classes = np.asarray(handle.attrs["classes"])
    group = handle[POSITIONS_GROUP]
    index = [(name, i, int(label)) for name in sorted(group) for i, label in enumerate(group[name]["label"][()])]
    rng = stream(seed)
    tiles = []
    for k, (v, w) in enumerate(classes):
        members = [entry for entry in index if entry[2] == k]
        picks = rng.permutation(len(members))[:per_class]
        for j in range(per_class):
            if j < len(picks):
                name, i, _ = members[picks[j]]
                pos = group[name]
                vel = pos["velocity"][i]
                caption = f"class {k} [{v:.1f}, {w:+.1f}]  sent [{vel[0]:.2f}, {vel[1]:+.2f}]  position {name}"
                tiles.append(pair_tile(pos["image1"][i], pos["image2"][i], caption))
            else:
                blank = np.full_like(tiles[0], 255) if tiles else None
                if blank is not None:
                    tiles.append(blank)
    return tile_grid(tiles, per_class)
