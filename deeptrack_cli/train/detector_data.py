"""The detector's data: every frame of continuous recordings with its robot labels, and its training targets.

A recording keeps, per frame, every robot the camera saw (``robot_labels``, data/episodes/layout.py)
and, in a drawn world, the true free-floor scan; several recordings (one per world) are read as
one set. The targets are CenterNet's: a Gaussian at each robot's box centre on the stride-4 map
(exactly 1 at its cell) and, at that cell, the box, place, heading and velocity. A robot showing
fewer than ``LEAST_ASKED_PIXELS`` pixels is neither a robot to find nor background: its Gaussian peaks
just under 1, so the heatmap's loss neither asks for it nor punishes finding it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.configs.detector import BEARING_SCALE, MOTION_SCALE, DetectorConfig
from deeptrack_cli.configs.loader import config_from_dict
from deeptrack_cli.configs.sim import CameraConfig
from deeptrack_cli.data.episodes import reader
from deeptrack_cli.data.episodes.layout import (
    EPISODES_GROUP,
    FRAMES,
    FREE_RANGE_TRUTH,
    ROBOT_COUNTS,
    ROBOT_LABELS,
    episodes_fingerprint,
    has_robot_labels,
)
from deeptrack_cli.data.robot_labels import ROBOT_COLUMNS
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.model.detector import column_bearings
from deeptrack_cli.perception.scores import pixels_at

LEAST_ASKED_PIXELS = 20  # at 160x120: a robot showing fewer pixels is not asked for (nor punished)
COLUMN = {name: k for k, name in enumerate(ROBOT_COLUMNS)}


def data_files(data: str) -> list[Path]:
    """The recordings `--data` names: one path, or several joined by commas."""
    paths = [Path(part.strip()) for part in data.split(",") if part.strip()]
    if not paths:
        raise UserInputError("--data names no file; give one or more continuous recordings, joined by commas")
    return paths


@dataclass
class DetectionFrames:
    """Every frame of some recordings, in memory, with its labels."""

    frames: np.ndarray  # (N, H, W, 3) uint8
    previous: np.ndarray  # (N,) index of the frame before each (itself at an episode's start)
    label_start: np.ndarray  # (N + 1,) frame n's robots are labels[label_start[n]:label_start[n + 1]]
    labels: np.ndarray  # (R, len(ROBOT_COLUMNS)) float32
    free_floor: np.ndarray  # (N, bins) m, NaN where the recording has no scan (the empty world)
    episode: np.ndarray  # (N,) index into ``episodes``
    time: np.ndarray  # (N,) s
    follower_pose: np.ndarray  # (N, 3)
    episodes: list[tuple[int, str, str]]  # (file index, episode name, world) per episode
    files: list[dict]  # per file: path, fingerprint, world, episodes

    def __len__(self) -> int:
        return len(self.frames)

    def robots(self, n: int) -> np.ndarray:
        return self.labels[self.label_start[n]:self.label_start[n + 1]]

    def world_of(self, n: int) -> str:
        return self.episodes[self.episode[n]][2]

    def select(self, episode_names: tuple[str, ...]) -> np.ndarray:
        """(N,) bool: the frames of the episodes named (by number or name, in every recording)."""
        wanted = {f"{int(name):04d}" if str(name).isdigit() else str(name) for name in episode_names}
        return np.array([self.episodes[e][1] in wanted for e in self.episode], bool)


def recording_world(handle: h5py.File) -> str:
    return json.loads(handle.attrs.get("config", "{}")).get("world", {}).get("world", "empty")


def stored_camera(handle: h5py.File) -> dict:
    """The camera settings a recording's config stores."""
    return json.loads(handle.attrs.get("config", "{}")).get("sim", {}).get("camera", {})


def camera_of(handle: h5py.File) -> tuple[int, int, float]:
    """(width, height, hfov_deg) of a recording's camera."""
    width, height = (int(v) for v in handle.attrs["image_size"])
    return width, height, float(stored_camera(handle).get("hfov_deg", 60.0))


def recording_camera(path: Path) -> CameraConfig:
    """The camera a recording was made with, as its config stores it."""
    with reader.open_episodes(path) as handle:
        return config_from_dict(CameraConfig, stored_camera(handle), "camera")


def check_recordings(paths: list[Path]) -> tuple[int, int, float]:
    """Every file a continuous recording with robot labels, all from one camera; that camera."""
    cameras = {}
    for path in paths:
        with reader.open_episodes(path) as handle:
            group = handle[EPISODES_GROUP]
            unlabelled = [name for name in sorted(group) if not has_robot_labels(group[name])]
            if unlabelled:
                raise UserInputError(f"{path} keeps no robot labels (episode {unlabelled[0]}: recorded before they "
                                     "were kept); collect it again with `deeptrack collect --mode continuous`")
            cameras[path] = camera_of(handle)
    if len(set(cameras.values())) > 1:
        listing = ", ".join(f"{p} {w}x{h} {f:g} deg" for p, (w, h, f) in cameras.items())
        raise UserInputError(f"the recordings come from different cameras ({listing}); give recordings of one "
                             "--image-size")
    return next(iter(cameras.values()))


def check_frame_size(config: DetectorConfig, camera: tuple[int, int, float], where: str) -> None:
    width, height, hfov = camera
    if (width, height) != (config.width, config.height) or abs(hfov - config.hfov_deg) > 1e-6:
        raise UserInputError(f"{where} is {width}x{height} px at {hfov:g} deg but the detector reads "
                             f"{config.width}x{config.height} px at {config.hfov_deg:g} deg; give recordings made "
                             f"with --image-size {config.width}x{config.height}, or train a detector on these")


def recording_records(paths: list[Path]) -> list[dict]:
    """What a run folder records of each recording: path, fingerprint, world, episodes and frames."""
    records = []
    for path in paths:
        with reader.open_episodes(path) as handle:
            group = handle[EPISODES_GROUP]
            records.append({"path": str(path.resolve()), "fingerprint": episodes_fingerprint(handle),
                            "world": recording_world(handle), "episodes": len(group),
                            "frames": sum(group[name][FRAMES].shape[0] for name in group)})
    return records


def load_frames(paths: list[Path], on_progress: Callable[[int, int], None] | None = None) -> DetectionFrames:
    """Every frame of ``paths`` (checked by ``check_recordings``) in memory, with labels and scans."""
    parts: dict[str, list] = {key: [] for key in ("frames", "counts", "labels", "floor", "time", "pose")}
    episodes, previous, episode_of = [], [], []
    files = recording_records(paths)
    total, done, start = sum(f["frames"] for f in files), 0, 0
    for index, path in enumerate(paths):
        with reader.open_episodes(path) as handle:
            world, group = recording_world(handle), handle[EPISODES_GROUP]
            for name in sorted(group):
                episode = group[name]
                frames = episode[FRAMES][()]
                n = len(frames)
                parts["frames"].append(frames)
                parts["counts"].append(episode[ROBOT_COUNTS][()])
                parts["labels"].append(episode[ROBOT_LABELS][()].astype(np.float32))
                floor = episode[FREE_RANGE_TRUTH][()] if FREE_RANGE_TRUTH in episode else None
                parts["floor"].append(floor)
                parts["time"].append(episode["time"][()])
                parts["pose"].append(episode["follower_pose"][()])
                previous.append(start + np.maximum(np.arange(n) - 1, 0))
                episode_of.append(np.full(n, len(episodes)))
                episodes.append((index, name, world))
                start += n
                done += n
                if on_progress:
                    on_progress(done, total)
    bins = next((f.shape[1] for f in parts["floor"] if f is not None), 12)
    floor = [f if f is not None else np.full((len(t), bins), np.nan) for f, t in zip(parts["floor"], parts["time"],
                                                                                      strict=True)]
    counts = np.concatenate(parts["counts"])
    return DetectionFrames(
        frames=np.concatenate(parts["frames"]), previous=np.concatenate(previous),
        label_start=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        labels=np.concatenate(parts["labels"]).reshape(-1, len(ROBOT_COLUMNS)),
        free_floor=np.concatenate(floor).astype(np.float32), episode=np.concatenate(episode_of),
        time=np.concatenate(parts["time"]), follower_pose=np.concatenate(parts["pose"]).astype(np.float64),
        episodes=episodes, files=files)


@dataclass
class DetectionTargets:
    """A batch's training targets: the heatmap whole, the rest at each robot's centre cell."""

    heatmap: np.ndarray  # (B, 1, rows, cols) float32
    where: np.ndarray  # (P, 3) [frame in batch, row, col] of each robot asked for
    offset: np.ndarray  # (P, 2)
    size: np.ndarray  # (P, 2)
    place: np.ndarray  # (P, 2)
    heading: np.ndarray  # (P, 2)
    motion: np.ndarray  # (P, 2)
    free_floor: np.ndarray  # (B, bins) / scale, NaN where unknown


def mirrored_rows(rows: np.ndarray, width: int) -> np.ndarray:
    """Label rows of the horizontally mirrored frame: the box's x, the place's left, heading and turn negated."""
    out = rows.copy()
    out[:, COLUMN["box_x"]] = width - rows[:, COLUMN["box_x"]] - rows[:, COLUMN["box_width"]]
    for name in ("left", "heading", "w"):
        out[:, COLUMN[name]] = -rows[:, COLUMN[name]]
    return out


def batch_targets(data: DetectionFrames, indices: np.ndarray, flips: np.ndarray,
                  config: DetectorConfig) -> DetectionTargets:
    """The targets of frames ``indices``, mirrored where ``flips``."""
    rows_n, cols_n = config.cells
    s = config.stride
    heatmap = np.zeros((len(indices), 1, rows_n, cols_n), np.float32)
    ys, xs = np.mgrid[0:rows_n, 0:cols_n]
    asked: dict[str, list] = {key: [] for key in ("where", "offset", "size", "place", "heading", "motion")}
    for b, (n, flip) in enumerate(zip(indices, flips, strict=True)):
        robots = data.robots(n)
        if flip:
            robots = mirrored_rows(robots, config.width)
        for robot in robots:
            _add_robot(robot, b, heatmap[b, 0], xs, ys, s, config, asked)
    floor = data.free_floor[indices].copy()
    floor[flips] = floor[flips][:, ::-1]
    floor = np.minimum(floor / config.free_floor_scale, 1.0)
    arrays = {key: np.asarray(value, np.float32).reshape(-1, 2) for key, value in asked.items() if key != "where"}
    return DetectionTargets(heatmap=heatmap, where=np.asarray(asked["where"], np.int64).reshape(-1, 3),
                            free_floor=floor.astype(np.float32), **arrays)


def _add_robot(robot: np.ndarray, b: int, heat: np.ndarray, xs: np.ndarray, ys: np.ndarray, s: int,
               config: DetectorConfig, asked: dict[str, list]) -> None:
    width, height = robot[COLUMN["box_width"]], robot[COLUMN["box_height"]]
    cx, cy = (robot[COLUMN["box_x"]] + width / 2) / s, (robot[COLUMN["box_y"]] + height / 2) / s
    col, row = min(int(cx), heat.shape[1] - 1), min(int(cy), heat.shape[0] - 1)
    sigma = max(0.6, float(np.sqrt(width * height)) / s / 6)
    gaussian = np.exp(-((xs - col) ** 2 + (ys - row) ** 2) / (2 * sigma**2))
    if robot[COLUMN["pixels"]] < pixels_at(LEAST_ASKED_PIXELS, config.width, config.height):  # not asked, not punished
        np.maximum(heat, 0.99 * gaussian, out=heat)
        return
    np.maximum(heat, gaussian, out=heat)
    forward, left = robot[COLUMN["forward"]], robot[COLUMN["left"]]
    bearing = np.arctan2(left, forward)
    asked["where"].append((b, row, col))
    asked["offset"].append((cx - col, cy - row))
    asked["size"].append((np.log(max(width, 1.0) / s), np.log(max(height, 1.0) / s)))
    asked["place"].append((np.log(max(np.hypot(forward, left), 0.05)),
                           (bearing - column_bearings(config, cx * s)) / BEARING_SCALE))
    heading = robot[COLUMN["heading"]]
    asked["heading"].append((np.sin(heading), np.cos(heading)))
    asked["motion"].append((robot[COLUMN["v"]] / MOTION_SCALE[0], robot[COLUMN["w"]] / MOTION_SCALE[1]))


def batch_images(data: DetectionFrames, indices: np.ndarray, flips: np.ndarray, frames: int) -> np.ndarray:
    """(B, H, W, 3 x frames) uint8: each frame (and the one before it, for a two-frame detector), mirrored where
    ``flips``."""
    images = data.frames[indices]
    if frames == 2:
        images = np.concatenate([images, data.frames[data.previous[indices]]], axis=3)
    images[flips] = images[flips][:, :, ::-1]
    return images
