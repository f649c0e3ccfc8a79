"""Reading a continuous dataset: open with a clear error, summarise, check, draw a gallery."""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from deeptrack_cli.configs.world import stored_world
from deeptrack_cli.data.dataset import READ_ERRORS, root_config
from deeptrack_cli.data.episodes.layout import (
    EPISODES_GROUP,
    FORMAT_NAME,
    FORMAT_VERSION,
    FRAMES,
    ROBOT_COUNTS,
    ROBOT_LABELS,
    TICK_DATASETS,
    episodes_fingerprint,
    has_robot_labels,
)
from deeptrack_cli.data.robot_labels import label_problems, label_summary, labels_line
from deeptrack_cli.errors import UserInputError
from deeptrack_cli.viz.gallery import pair_tile, tile_grid

REPAIR = "collect it again with `deeptrack collect --mode continuous`"


def open_episodes(path: str | Path, every_episode: bool = True) -> h5py.File:
    """Open a continuous dataset for reading, or raise a UserInputError saying why it is not one.

    ``every_episode``: refuse a file with fewer episodes than its config asks for (a reader must
    not train or score on what is left of it silently); `info` opens it to list what is wrong.
    """
    path = Path(path)
    if not path.is_file():
        raise UserInputError(f"dataset {path} does not exist; make one with "
                             f"`deeptrack collect --mode continuous --out {path}`")
    try:
        handle = h5py.File(path, "r")
    except (OSError, ValueError):
        raise UserInputError(f"{path} is not a readable HDF5 file; {REPAIR}") from None
    try:
        if handle.attrs.get("format") != FORMAT_NAME or not isinstance(handle.get(EPISODES_GROUP), h5py.Group):
            raise UserInputError(f"{path} is not a continuous deeptrack dataset (no '{FORMAT_NAME}' format)")
        if int(handle.attrs.get("format_version", -1)) > FORMAT_VERSION:
            raise UserInputError(f"{path} has a newer format version; upgrade deeptrack to read it")
        problems = structure_problems(handle) + (missing_episodes(handle) if every_episode else [])
        if problems:
            raise UserInputError(f"{path} is a damaged continuous dataset: {problems[0]}; {REPAIR}")
    except BaseException:
        handle.close()
        raise
    return handle


def missing_episodes(handle: h5py.File) -> list[str]:
    """The episode count against the config's: a file with a group removed is not what it claims."""
    try:
        expected = root_config(handle).get("continuous", {}).get("episodes")
        found = len(handle[EPISODES_GROUP])
    except READ_ERRORS as err:
        return [f"it cannot be read ({type(err).__name__}: {str(err)[:100]})"]
    return [f"{found} episodes, the config asks for {expected}"] if expected is not None and found != expected else []


def structure_problems(handle: h5py.File) -> list[str]:
    """What every reader relies on: the config, the image size, equal-length tick datasets."""
    try:
        root_config(handle)
        width, height = (int(v) for v in handle.attrs["image_size"])
        problems = []
        for name, group in handle[EPISODES_GROUP].items():
            frames = group[FRAMES]
            if frames.shape[1:] != (height, width, 3):
                problems.append(f"episode {name}: frames of shape {frames.shape[1:]}, not {(height, width, 3)}")
            for key, (shape, _dtype) in TICK_DATASETS.items():
                if key not in group:
                    problems.append(f"episode {name}: no '{key}' dataset")
                elif group[key].shape != (frames.shape[0], *shape):
                    problems.append(f"episode {name}: '{key}' has shape {group[key].shape}, "
                                    f"not {(frames.shape[0], *shape)}")
            problems += label_problems(f"episode {name}", group, ROBOT_LABELS, ROBOT_COUNTS, frames.shape[0])
        return problems
    except READ_ERRORS as err:
        return [f"it cannot be read ({type(err).__name__}: {str(err)[:100]})"]


def robot_label_summary(group: h5py.Group) -> dict[str, float] | None:
    """How many robots the episodes' labels hold (``label_summary``) and in how many episodes; None when no
    episode keeps labels."""
    labelled = [episode for episode in group.values() if has_robot_labels(episode)]
    if not labelled:
        return None
    rows = np.concatenate([episode[ROBOT_LABELS][()] for episode in labelled])
    counts = np.concatenate([episode[ROBOT_COUNTS][()] for episode in labelled])
    return {"episodes": len(labelled), **label_summary(rows, counts)}


@dataclass
class EpisodeSummary:
    path: str
    fingerprint: str
    episodes: int
    frames: int
    seconds: float  # simulated, all episodes
    image_size: tuple[int, int]
    camera_hz: int
    visible_fraction: float
    scenarios: dict[str, int]
    end_reasons: dict[str, int]
    ranges: dict[str, tuple[float, float, float]]  # quantity -> (5th percentile, median, 95th)
    config: dict = field(default_factory=dict)
    robot_labels: dict | None = None  # robot_label_summary: None for a file recorded before labels were kept


def summarize_episodes(handle: h5py.File) -> EpisodeSummary:
    group = handle[EPISODES_GROUP]
    rel = np.concatenate([g["target_relative"][()] for g in group.values()]) if len(group) else np.zeros((0, 3))
    visible = np.concatenate([g["visible"][()] for g in group.values()]) if len(group) else np.zeros(0, bool)
    velocity = np.concatenate([g["target_velocity"][()] for g in group.values()]) if len(group) else np.zeros((0, 2))
    hz = int(handle.attrs["camera_hz"])
    quantities = {
        "distance_m": np.hypot(rel[:, 0], rel[:, 1]),
        "bearing_deg": np.degrees(np.arctan2(rel[:, 1], rel[:, 0])),
        "heading_deg": np.degrees(rel[:, 2]),
        "target_v_mps": velocity[:, 0],
        "target_w_radps": velocity[:, 1],
    }
    ranges = {name: tuple(float(x) for x in np.percentile(values, [5, 50, 95])) if len(values) else (math.nan,) * 3
              for name, values in quantities.items()}
    return EpisodeSummary(
        path=handle.filename, fingerprint=episodes_fingerprint(handle), episodes=len(group), frames=len(rel),
        seconds=len(rel) / hz, image_size=tuple(int(v) for v in handle.attrs["image_size"]), camera_hz=hz,
        visible_fraction=float(visible.mean()) if len(visible) else math.nan,
        scenarios=dict(Counter(str(g.attrs["scenario"]) for g in group.values())),
        end_reasons=dict(Counter(str(g.attrs["end_reason"]) for g in group.values())),
        ranges=ranges, config=root_config(handle), robot_labels=robot_label_summary(group),
    )


def check_episodes(handle: h5py.File) -> list[str]:
    """Everything ``info --check`` judges: the count, the clock, finite poses, visibility."""
    problems = [*structure_problems(handle), *missing_episodes(handle)]
    group = handle[EPISODES_GROUP]
    period = 1.0 / int(handle.attrs["camera_hz"])
    for name, episode in group.items():
        t = episode["time"][()]
        if len(t) == 0:
            problems.append(f"episode {name} has no frames")
            continue
        if abs(t[0]) > 1e-9 or not np.allclose(np.diff(t), period, atol=1e-6):
            problems.append(f"episode {name}: timestamps are not one camera period ({period:g} s) apart from 0")
        for key in ("target_relative", "target_velocity", "follower_command"):
            if not np.all(np.isfinite(episode[key][()])):
                problems.append(f"episode {name}: '{key}' holds a value that is not finite")
        if not episode["visible"][0]:
            problems.append(f"episode {name}: the target is not visible in its first frame")
    return problems


def episode_gallery(handle: h5py.File, count: int = 8, gap_ticks: int = 5) -> np.ndarray:
    """Frame pairs ``gap_ticks`` apart from spread-out episodes, captioned with the truth at the second."""
    group = handle[EPISODES_GROUP]
    names = sorted(group)
    picks = [names[int(k)] for k in np.linspace(0, len(names) - 1, min(count, len(names)))] if names else []
    tiles = []
    for name in picks:
        episode = group[name]
        n = episode[FRAMES].shape[0]
        second = min(n - 1, max(gap_ticks, n // 2))
        first = max(second - gap_ticks, 0)
        x, y, yaw = episode["target_relative"][second]
        v, w = episode["target_velocity"][second]
        caption = (f"ep {name} t {episode['time'][second]:.1f}s d {math.hypot(x, y):.2f} m "
                   f"b {math.degrees(math.atan2(y, x)):+.0f} h {math.degrees(yaw):+.0f} deg v {v:.2f} w {w:+.2f}")
        tiles.append(pair_tile(episode[FRAMES][first], episode[FRAMES][second], caption))
    return tile_grid(tiles, columns=2)


def format_episode_summary(s: EpisodeSummary) -> str:
    lines = [
        f"file            {s.path}",
        "format          continuous episodes",
        f"fingerprint     {s.fingerprint}",
        f"episodes        {s.episodes}",
        f"frames          {s.frames} ({s.seconds:.0f} s at {s.camera_hz} Hz)",
        f"image size      {s.image_size[0]}x{s.image_size[1]}",
        f"visible         {100 * s.visible_fraction:.2f} % of frames show the target",
        f"world           {stored_world(s.config).describe()}",
        f"scenarios       {', '.join(f'{k} {v}' for k, v in sorted(s.scenarios.items()))}",
        f"episode ends    {', '.join(f'{k} {v}' for k, v in sorted(s.end_reasons.items()))}",
        f"robot labels    {labels_line(s.robot_labels)}",
        "",
        "quantity         5 %   median     95 %",
    ]
    for name, (lo, mid, hi) in s.ranges.items():
        lines.append(f"{name:<14}{lo:>7.2f}{mid:>9.2f}{hi:>9.2f}")
    lines += ["", "config", json.dumps(s.config, indent=2)]
    return "\n".join(lines)
