"""Pairs decoded and resized once into memory at the network's input size (uint8, NHWC).

Decoding a 640x480 pair and resizing it costs as much as a training step, so it is done
once per process, not once per epoch; cross-validation decodes the dataset once for all folds.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import h5py
import numpy as np

from deeptrack_cli.data.layout import POSITIONS_GROUP
from deeptrack_cli.model.inference import resize_square
from deeptrack_cli.model.network import FULL_ROWS
from deeptrack_cli.train.task import Batch


@dataclass
class PairSet:
    """Pairs in memory: images (N, S, S, 3) uint8, labels, commanded velocities, positions."""

    image1: np.ndarray
    image2: np.ndarray
    label: np.ndarray
    velocity: np.ndarray
    position: np.ndarray  # (N,) position name of each pair
    index: np.ndarray  # (N,) row of each pair within its position in the file
    rows: tuple[float, float] = FULL_ROWS  # the band of each frame that was resized

    def __len__(self) -> int:
        return len(self.label)

    def subset(self, positions: list[str]) -> PairSet:
        """The pairs of ``positions``, in file order."""
        return self.where(np.isin(self.position, positions))

    def where(self, keep: np.ndarray) -> PairSet:
        """The pairs where the boolean mask ``keep`` is true, in order."""
        return PairSet(self.image1[keep], self.image2[keep], self.label[keep], self.velocity[keep],
                       self.position[keep], self.index[keep], self.rows)

    @property
    def input_size(self) -> int:
        return self.image1.shape[1]

    def batch(self, idx: np.ndarray) -> Batch:
        """The pairs ``idx`` as a training batch (labels and velocities copied: the mirror edits them)."""
        return Batch(self.image1[idx], self.image2[idx], self.label[idx].copy(), self.velocity[idx].copy())


def load_pairs(handle: h5py.File, positions: list[str], size: int,
               on_progress: Callable[[int, int], None] | None = None, *,
               rows: tuple[float, float] = FULL_ROWS) -> PairSet:
    group = handle[POSITIONS_GROUP]
    total = sum(group[name]["label"].shape[0] for name in positions)
    image1 = np.empty((total, size, size, 3), np.uint8)
    image2 = np.empty_like(image1)
    labels, velocity, names, indices = [], [], [], []
    row = 0
    for name in positions:
        pos = group[name]
        for i in range(pos["label"].shape[0]):
            image1[row] = resize_square(pos["image1"][i], size, rows)
            image2[row] = resize_square(pos["image2"][i], size, rows)
            row += 1
            if on_progress and (row % 50 == 0 or row == total):
                on_progress(row, total)
        labels.append(pos["label"][()])
        velocity.append(pos["velocity"][()])
        names += [name] * pos["label"].shape[0]
        indices.append(np.arange(pos["label"].shape[0]))
    return PairSet(image1, image2, np.concatenate(labels).astype(np.int64),
                   np.concatenate(velocity).astype(np.float32), np.asarray(names), np.concatenate(indices),
                   tuple(rows))
