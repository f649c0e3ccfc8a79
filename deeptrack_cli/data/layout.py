"""The HDF5 layout of a stop-and-go dataset: names, attributes, and how a group is created."""

from __future__ import annotations

import hashlib
import json

import h5py
import numpy as np

from deeptrack_cli.configs.collect import content_fields
from deeptrack_cli.data.robot_labels import has_labels
from deeptrack_cli.formats import PAIRS_FORMAT

FORMAT_NAME = PAIRS_FORMAT
FORMAT_VERSION = 1
POSITIONS_GROUP = "positions"

IMAGE_DATASETS = ("image1", "image2")
# name -> (per-pair shape, dtype) of the small per-pair datasets
TABLE_DATASETS: dict[str, tuple[tuple[int, ...], str]] = {
    "label": ((), "int64"),
    "velocity": ((2,), "float32"),
    "follower_pose": ((3,), "float32"),
    "target_pose_before": ((3,), "float32"),
    "target_pose_after": ((3,), "float32"),
    "target_visible": ((), "bool"),
}
PAIR_DATASETS = IMAGE_DATASETS + tuple(TABLE_DATASETS)
# every robot each frame of a pair shows (image1, image2), in the table of data/robot_labels.py: per pair how many
# robots the frame shows, and one row per robot seen, pair after pair. Files collected before these were kept have
# none (``has_pair_labels``); the fingerprint leaves them out, so a file keeps it with or without them.
PAIR_LABELS = (("robot_labels1", "robot_counts1"), ("robot_labels2", "robot_counts2"))  # (labels, counts) a frame
PAIR_LABEL_DATASETS = tuple(name for frame in PAIR_LABELS for name in frame)


def has_pair_labels(group: h5py.Group) -> bool:
    """Whether a position keeps every robot seen in both frames of each pair (older files do not)."""
    return all(has_labels(group, labels, counts) for labels, counts in PAIR_LABELS)


def position_name(index: int) -> str:
    return f"{index:02d}"


def image_filter(compression: str, level: int) -> dict:
    """h5py keyword arguments for the image datasets."""
    if compression == "gzip":
        return {"compression": "gzip", "compression_opts": level}
    if compression == "lzf":
        return {"compression": "lzf"}
    return {}


def create_pair_datasets(group: h5py.Group, count: int, height: int, width: int,
                         compression: str, level: int) -> None:
    """Empty datasets for ``count`` pairs: one image per chunk, so one pair reads alone."""
    for name in IMAGE_DATASETS:
        group.create_dataset(name, shape=(count, height, width, 3), dtype="uint8",
                             chunks=(1, height, width, 3), **image_filter(compression, level))
    for name, (shape, dtype) in TABLE_DATASETS.items():
        group.create_dataset(name, shape=(count, *shape), dtype=dtype)


def dataset_fingerprint(file: h5py.File) -> str:
    """A short hash of what decides the data: the collect config and every label and velocity.

    Run-only fields (the output path, the worker count) are left out, so a copied or moved
    file keeps its fingerprint and the split files made for it.
    """
    content = content_fields(json.loads(file.attrs.get("config", "{}")))
    digest = hashlib.sha256(json.dumps(content, sort_keys=True).encode())
    group = file[POSITIONS_GROUP]
    for name in sorted(group):
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(group[name]["label"][()]).tobytes())
        digest.update(np.ascontiguousarray(group[name]["velocity"][()]).tobytes())
    return digest.hexdigest()[:16]
