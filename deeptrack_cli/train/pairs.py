"""Training pairs of either dataset kind, decoded and resized once into memory at the network's input size.

Decoding a 640x480 pair and resizing it costs as much as a training step, so it is done
once per process, not once per epoch; cross-validation decodes the dataset once for all folds.

A stop-and-go dataset gives ``PairSet``: I1 and I2 as collected, with their label and commanded
velocity. A continuous dataset gives ``EpisodePairs``: its frames, and the pairs formed
``gap_ticks`` frames apart, as the learned follower sees them (the frame k camera periods
back, the frame now). Their targets: the target's relative pose in the second frame, the
target's velocity over the interval (the mean of its commands), whether the target is in each
frame, and the follower's own mean commanded velocity over the interval, which the network
takes as an input: the image change mixes both robots' motion.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import h5py
import numpy as np

from deeptrack_cli.configs.network import NO_WINDOW, WindowSpec
from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.data.episodes.layout import DISTRACTORS, EPISODES_GROUP, FRAMES, FREE_RANGE_TRUTH
from deeptrack_cli.data.layout import POSITIONS_GROUP
from deeptrack_cli.domain.classes import nearest_class
from deeptrack_cli.formats import CONTINUOUS, STOP_AND_GO
from deeptrack_cli.model.network import FREE_RANGE_BINS, FULL_ROWS
from deeptrack_cli.model.window import cut_pair, resize_square
from deeptrack_cli.train.task import Batch


@dataclass
class PairSet:
    """Pairs in memory: images (N, S, S, 3) uint8, labels, commanded velocities, positions."""

    kind: ClassVar[str] = STOP_AND_GO  # the dataset kind they were decoded from

    image1: np.ndarray
    image2: np.ndarray
    label: np.ndarray
    velocity: np.ndarray
    position: np.ndarray  # (N,) position name of each pair
    index: np.ndarray  # (N,) row of each pair within its position in the file
    rows: tuple[float, float] = FULL_ROWS  # the band of each frame that was resized
    window: WindowSpec = NO_WINDOW  # how the frames were cut around the target (model/window.py)
    placed: np.ndarray | None = None  # (N,) with a window: it was placed (else the pair fell back to the band)

    def __len__(self) -> int:
        return len(self.label)

    @property
    def view(self) -> tuple:
        """What of each frame the images hold: (size, rows, window spec), as a network config names it."""
        return self.input_size, tuple(self.rows), self.window

    @property
    def fallbacks(self) -> int:
        """Pairs decoded without a window because the detector found no target in I1 (or, with a
        window per frame, in either frame)."""
        return 0 if self.placed is None else int((~self.placed).sum())

    def subset(self, positions: list[str]) -> PairSet:
        """The pairs of ``positions``, in file order."""
        return self.where(np.isin(self.position, positions))

    def where(self, keep: np.ndarray) -> PairSet:
        """The pairs where the boolean mask ``keep`` is true, in order."""
        return PairSet(self.image1[keep], self.image2[keep], self.label[keep], self.velocity[keep],
                       self.position[keep], self.index[keep], self.rows, self.window,
                       None if self.placed is None else self.placed[keep])

    @property
    def input_size(self) -> int:
        return self.image1.shape[1]

    def batch(self, idx: np.ndarray) -> Batch:
        """The pairs ``idx`` as a training batch (labels and velocities copied: the mirror edits them)."""
        return Batch(self.image1[idx], self.image2[idx], self.label[idx].copy(), self.velocity[idx].copy())


def load_pairs(handle: h5py.File, positions: list[str], size: int,
               on_progress: Callable[[int, int], None] | None = None, *,
               rows: tuple[float, float] = FULL_ROWS, window: WindowSpec = NO_WINDOW) -> PairSet:
    """The pairs of ``positions`` decoded as a network of that view takes them (model/window.py)."""
    group = handle[POSITIONS_GROUP]
    total = sum(group[name]["label"].shape[0] for name in positions)
    channels = window.channels
    image1 = np.empty((total, size, size, channels), np.uint8)
    image2 = np.empty_like(image1)
    placed = np.zeros(total, bool)
    labels, velocity, names, indices = [], [], [], []
    row = 0
    for name in positions:
        pos = group[name]
        for i in range(pos["label"].shape[0]):
            image1[row], image2[row], placed[row] = cut_pair(pos["image1"][i], pos["image2"][i], size, rows, window)
            row += 1
            if on_progress and (row % 50 == 0 or row == total):
                on_progress(row, total)
        labels.append(pos["label"][()])
        velocity.append(pos["velocity"][()])
        names += [name] * pos["label"].shape[0]
        indices.append(np.arange(pos["label"].shape[0]))
    return PairSet(image1, image2, np.concatenate(labels).astype(np.int64),
                   np.concatenate(velocity).astype(np.float32), np.asarray(names), np.concatenate(indices),
                   tuple(rows), window, placed if window.fraction else None)


@dataclass
class EpisodePairs:
    """Frames (F, S, S, 3) in memory and the pairs (N) formed from them."""

    kind: ClassVar[str] = CONTINUOUS

    frames: np.ndarray
    first: np.ndarray  # (N,) frame index of each pair's first frame
    second: np.ndarray  # (N,) ... and of its second
    pose: np.ndarray  # (N, 3) [distance m, bearing rad, heading rad] of the target in the second frame
    velocity: np.ndarray  # (N, 2) the target's mean [v, w] over the interval
    own_velocity: np.ndarray  # (N, 2) the follower's mean commanded [v, w] over the interval
    visible: np.ndarray  # (N,) the target is in the second frame
    visible_first: np.ndarray  # (N,) ... and in the first
    label: np.ndarray  # (N,) nearest class of ``velocity``
    episode: np.ndarray  # (N,) episode name of each pair
    rows: tuple[float, float] = FULL_ROWS  # the band of each frame that was resized
    # (N, FREE_RANGE_BINS) the true free range of the second frame, m; NaN where the file has none (the empty world)
    free_range: np.ndarray | None = None
    # (N,) another robot stands in the second frame's view close to the visible target's bearing
    # (``crowded_pairs``): the moments where a look-alike can be read instead; False without distractors
    crowded: np.ndarray | None = None
    # how the frames were cut around the target (model/window.py); with a window ``frames`` holds each
    # pair's two cut images (a frame is cut differently in each pair it belongs to), not the frames
    window: WindowSpec = NO_WINDOW
    placed: np.ndarray | None = None  # (N,) with a window: it was placed (else the pair fell back to the band)

    def __len__(self) -> int:
        return len(self.first)

    @property
    def input_size(self) -> int:
        return self.frames.shape[1]

    @property
    def view(self) -> tuple:
        """(size, rows, window spec), as a network config names it."""
        return self.input_size, tuple(self.rows), self.window

    @property
    def fallbacks(self) -> int:
        """Pairs decoded without a window because the detector found no target in the first frame."""
        return 0 if self.placed is None else int((~self.placed).sum())

    def where(self, keep: np.ndarray) -> EpisodePairs:
        kept = {name: None if getattr(self, name) is None else getattr(self, name)[keep]
                for name in ("free_range", "crowded", "placed")}
        return EpisodePairs(self.frames, *(getattr(self, name)[keep] for name in (
            "first", "second", "pose", "velocity", "own_velocity", "visible", "visible_first", "label", "episode")),
                            self.rows, kept["free_range"], kept["crowded"], self.window, kept["placed"])

    def subset(self, episodes: list[str]) -> EpisodePairs:
        return self.where(np.isin(self.episode, episodes))

    def batch(self, idx: np.ndarray, images: bool = True) -> Batch:
        """The pairs ``idx`` as a training batch (``images=False``: the targets only, for losses)."""
        if images:
            image1, image2 = self.frames[self.first[idx]], self.frames[self.second[idx]]
        else:
            image1 = image2 = np.zeros((len(idx), 0), np.uint8)
        return Batch(image1, image2, self.label[idx].copy(),
                     self.velocity[idx].copy(), pose=self.pose[idx].copy(), own_velocity=self.own_velocity[idx].copy(),
                     visible=self.visible[idx].copy(), visible_first=self.visible_first[idx].copy(),
                     free_range=None if self.free_range is None else self.free_range[idx].copy())


def load_episode_pairs(handle: h5py.File, episodes: list[str], size: int, gap_ticks: int, classes: np.ndarray,
                       on_progress: Callable[[int, int], None] | None = None, *,
                       rows: tuple[float, float] = FULL_ROWS, window: WindowSpec = NO_WINDOW) -> EpisodePairs:
    """The pairs of ``episodes``, ``gap_ticks`` frames apart, decoded as a network of that view takes
    them: each frame resized once, or with a window each pair's two frames cut by the window placed
    from its first (model/window.py)."""
    group = handle[EPISODES_GROUP]
    counts = [group[name][FRAMES].shape[0] for name in episodes]
    total = sum(counts)
    stored = total if not window.fraction else 2 * sum(max(n - gap_ticks, 0) for n in counts)
    frames = np.empty((stored, size, size, window.channels), np.uint8)
    parts: dict[str, list[np.ndarray]] = {key: [] for key in (
        "first", "second", "pose", "velocity", "own_velocity", "visible", "visible_first", "episode", "free_range",
        "crowded", "placed")}
    row, done = 0, 0
    for name, n in zip(episodes, counts, strict=True):
        episode = group[name]
        second = np.arange(gap_ticks, n)
        first = second - gap_ticks
        if window.fraction:
            placed = _cut_episode_pairs(episode[FRAMES][()], first, second, frames[row:row + 2 * len(second)],
                                        size, rows, window)
            parts["first"].append(row + np.arange(len(second)))
            parts["second"].append(row + len(second) + np.arange(len(second)))
            parts["placed"].append(placed)
            row += 2 * len(second)
        else:
            for i in range(n):
                frames[row + i] = resize_square(episode[FRAMES][i], size, rows)
            parts["first"].append(row + first)
            parts["second"].append(row + second)
            row += n
        done += n
        if on_progress:
            on_progress(done, total)
        rel = episode["target_relative"][()].astype(np.float64)
        visible = episode["visible"][()].astype(bool)
        parts["pose"].append(np.stack([np.hypot(rel[second, 0], rel[second, 1]),
                                       np.arctan2(rel[second, 1], rel[second, 0]), rel[second, 2]], axis=1))
        parts["velocity"].append(_interval_means(episode["target_velocity"][()], first, gap_ticks))
        parts["own_velocity"].append(_interval_means(episode["follower_command"][()], first, gap_ticks))
        parts["visible"].append(visible[second])
        parts["visible_first"].append(visible[first])
        parts["episode"].append(np.full(len(second), name))
        truth = episode[FREE_RANGE_TRUTH][()] if FREE_RANGE_TRUTH in episode else None
        parts["free_range"].append(np.full((len(second), FREE_RANGE_BINS), np.nan) if truth is None
                                   else truth[second])
        others = episode[DISTRACTORS][()][second] if DISTRACTORS in episode else np.zeros((len(second), 0, 3))
        parts["crowded"].append(crowded_pairs(parts["pose"][-1], visible[second], others))
    joined = {key: np.concatenate(value) if value else np.zeros(0) for key, value in parts.items()}
    velocity = joined["velocity"].reshape(-1, 2).astype(np.float32)
    label = nearest_class(np.asarray(classes), velocity).astype(np.int64) if len(velocity) else np.zeros(0, np.int64)
    return EpisodePairs(frames, joined["first"].astype(np.int64), joined["second"].astype(np.int64),
                        joined["pose"].reshape(-1, 3).astype(np.float32), velocity,
                        joined["own_velocity"].reshape(-1, 2).astype(np.float32), joined["visible"].astype(bool),
                        joined["visible_first"].astype(bool), label, joined["episode"].astype(str), tuple(rows),
                        joined["free_range"].reshape(-1, FREE_RANGE_BINS).astype(np.float32),
                        joined["crowded"].astype(bool), window,
                        joined["placed"].astype(bool) if window.fraction else None)


def _cut_episode_pairs(raw: np.ndarray, first: np.ndarray, second: np.ndarray, out: np.ndarray, size: int,
                       rows: tuple[float, float], window: WindowSpec) -> np.ndarray:
    """Cut each pair's frames of one episode (``raw`` (F, H, W, 3)) into ``out``: the first images, then
    the second ones, in pair order; returns (N,) whether each pair's window was placed."""
    placed = np.zeros(len(first), bool)
    for k, (i, j) in enumerate(zip(first, second, strict=True)):
        out[k], out[len(first) + k], placed[k] = cut_pair(raw[i], raw[j], size, rows, window)
    return placed


CROWDED_BEARING_DEG = 10.0  # another robot this close in bearing to the target makes a pair crowded
VIEW_HALF_DEG = CameraConfig().hfov_deg / 2  # half the camera's horizontal field of view


def crowded_pairs(pose: np.ndarray, visible: np.ndarray, others: np.ndarray) -> np.ndarray:
    """(N,) the target is in view and another robot (``others`` (N, K, 3), relative [x, y, heading])
    stands in view within ``CROWDED_BEARING_DEG`` of its bearing."""
    if others.shape[1] == 0:
        return np.zeros(len(pose), bool)
    bearing = np.arctan2(others[..., 1], others[..., 0])
    in_view = (np.abs(bearing) < np.radians(VIEW_HALF_DEG)) & (others[..., 0] > 0)
    close = np.abs(bearing - pose[:, 1:2]) < np.radians(CROWDED_BEARING_DEG)
    return visible & (in_view & close).any(axis=1)


def _interval_means(values: np.ndarray, first: np.ndarray, gap: int) -> np.ndarray:
    """Mean of ``values`` over rows first .. first + gap - 1 (the commands in force over the interval)."""
    cumulative = np.concatenate([np.zeros((1, values.shape[1])), np.cumsum(values, axis=0)])
    return (cumulative[first + gap] - cumulative[first]) / gap
