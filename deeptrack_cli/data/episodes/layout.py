"""The HDF5 layout of a continuous dataset: one group per episode, frames stored once.

``/episodes/NNNN`` holds, per camera tick, the follower's frame and what was true when it was
taken. Pairs for training are formed later from frames k ticks apart, so a frame is never
stored twice and any frame gap can be chosen without collecting again.
"""

from __future__ import annotations

import hashlib
import json

import h5py
import numpy as np

from deeptrack_cli.configs.collect import content_fields
from deeptrack_cli.data.layout import image_filter
from deeptrack_cli.data.robot_labels import has_labels
from deeptrack_cli.formats import EPISODES_FORMAT

FORMAT_NAME = EPISODES_FORMAT
FORMAT_VERSION = 1
EPISODES_GROUP = "episodes"
FRAMES = "frames"
# name -> (per-tick shape, dtype); every one has one row per frame
TICK_DATASETS: dict[str, tuple[tuple[int, ...], str]] = {
    "time": ((), "float64"),  # s since the episode started
    "target_relative": ((3,), "float32"),  # [forward, left, heading] of the target from the follower
    "target_velocity": ((2,), "float32"),  # the target's commanded [v, w] from this tick on
    "follower_command": ((2,), "float32"),  # the follower's commanded [v, w] from this tick on
    "follower_pose": ((3,), "float32"),  # [x, y, yaw], unrolled world frame (relocations removed)
    "target_pose": ((3,), "float32"),
    "visible": ((), "bool"),  # the target's mask in the frame is not empty
}
# a drawn world with distractors also keeps, per tick, each one's [forward, left, heading] from the follower (T, K, 3)
DISTRACTORS = "distractor_relative"
# a drawn world also keeps, per tick, the true free range of the follower's view (T, FREE_RANGE_BINS), m:
# the labels of the follower's free-range head (envs/free_range.py)
FREE_RANGE_TRUTH = "free_range"
EPISODE_ATTRS = ("scenario", "standoff_m", "end_reason", "driver", "delay_ticks")
# every robot the camera sees in each frame, from the segmentation (perception/truth.py): one row per robot seen
# (the columns of data/robot_labels.py), frame after frame, and per frame how many rows it has; the labels of a
# detector of every robot. Files recorded before these were kept have neither (``has_robot_labels``).
ROBOT_LABELS = "robot_labels"
ROBOT_COUNTS = "robot_counts"
LABEL_DATASETS = (ROBOT_LABELS, ROBOT_COUNTS)


def has_robot_labels(group: h5py.Group) -> bool:
    """Whether an episode keeps every robot seen in each frame (episodes recorded before they were kept do not)."""
    return has_labels(group, ROBOT_LABELS, ROBOT_COUNTS)


def episode_name(index: int) -> str:
    return f"{index:04d}"


def create_episode_datasets(group: h5py.Group, height: int, width: int, compression: str, level: int) -> None:
    """Empty, growable datasets: an episode's length is known only when it ends."""
    group.create_dataset(FRAMES, shape=(0, height, width, 3), maxshape=(None, height, width, 3), dtype="uint8",
                         chunks=(1, height, width, 3), **image_filter(compression, level))
    for name, (shape, dtype) in TICK_DATASETS.items():
        group.create_dataset(name, shape=(0, *shape), maxshape=(None, *shape), dtype=dtype,
                             chunks=(256, *shape))


def append_row(dataset: h5py.Dataset, value) -> None:
    dataset.resize(dataset.shape[0] + 1, axis=0)
    dataset[-1] = value


def episodes_fingerprint(file: h5py.File) -> str:
    """A short hash of the collect config and every episode's relative poses and velocities."""
    content = content_fields(json.loads(file.attrs.get("config", "{}")))
    digest = hashlib.sha256(json.dumps(content, sort_keys=True).encode())
    group = file[EPISODES_GROUP]
    for name in sorted(group):
        digest.update(name.encode())
        for key in ("target_relative", "target_velocity", "follower_command"):
            digest.update(np.ascontiguousarray(group[name][key][()]).tobytes())
    return digest.hexdigest()[:16]
