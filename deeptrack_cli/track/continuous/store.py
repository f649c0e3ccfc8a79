"""How a finished continuous episode is stored: one ``.npz`` file, written whole, so an
interrupted run resumes from the episodes it has."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from deeptrack_cli.envs.episode import ServoEpisode, WorldEpisode
from deeptrack_cli.files import atomic_path


def episode_path(folder: Path, policy: str, index: int) -> Path:
    return folder / "episodes" / policy / f"{index:04d}.npz"


def save_episode(path: Path, episode: ServoEpisode, row: dict) -> None:
    arrays = {
        "time": np.asarray(episode.time), "distance": np.asarray(episode.distance),
        "bearing": np.asarray(episode.bearing), "visible": np.asarray(episode.visible),
        "target_command": np.asarray(episode.target_command).reshape(-1, 2),
        "follower_command": np.asarray(episode.follower_command).reshape(-1, 2),
        "follower_path": np.asarray(episode.follower_path).reshape(-1, 3),
        "target_path": np.asarray(episode.target_path).reshape(-1, 3),
    }
    if isinstance(episode, WorldEpisode) and episode.distractors:  # (T, K, 3) [forward, left, heading] per tick
        arrays["distractors"] = np.stack([np.asarray(d).reshape(-1, 3) for d in episode.distractors])
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        np.savez(handle, row=np.array(json.dumps(row)), **arrays)


def load_episode(path: Path) -> tuple[ServoEpisode, dict]:
    with np.load(path) as data:
        row = json.loads(str(data["row"]))
        kind, extra = ServoEpisode, {}
        if "distractors" in data.files:
            kind, extra = WorldEpisode, {"distractors": list(data["distractors"]),
                                         "collided_with": row.get("collided_with") or None}
        episode = kind(
            standoff=row["standoff_m"], time=list(data["time"]), distance=list(data["distance"]),
            bearing=list(data["bearing"]), visible=list(data["visible"]),
            target_command=list(data["target_command"]), follower_command=list(data["follower_command"]),
            follower_path=list(data["follower_path"]), target_path=list(data["target_path"]),
            lost_reason=row["lost_reason"] or None, relocations=row["relocations"], **extra,
        )
    episode.lost_time = episode.time[-1] if episode.lost_reason else None
    return episode, row
