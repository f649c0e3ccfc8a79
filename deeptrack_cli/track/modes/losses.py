"""Pictures of a run's lost episodes in a drawn world (``losses/`` in the run folder, viz/losses.py).

The room of an episode is not stored: it is drawn again from the run's own seed and the episode's
index, as the run drew it (envs/worlds.py), so the picture shows the obstacles the follower met.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from deeptrack_cli.envs.episode import ServoEpisode, WorldEpisode
from deeptrack_cli.envs.follow_spec import FollowSpec
from deeptrack_cli.viz.losses import plot_loss

LOSSES_FOLDER = "losses"


def loss_picture_path(folder: Path, policy: str, index: int) -> Path:
    return folder / LOSSES_FOLDER / f"{policy}_{index:04d}.png"


def draw_losses(spec: FollowSpec, folder: Path, episodes: dict[str, list[ServoEpisode]]) -> list[Path]:
    """One picture for every lost episode of every policy (none in a world that relocates: its room is endless);
    the paths written."""
    if spec.world.relocates:
        return []
    written = []
    for policy, runs in episodes.items():
        for index, episode in enumerate(runs):
            if episode.lost_reason is None or len(episode.time) < 2:
                continue
            room = spec.world_of(index).room
            distractors = np.asarray(episode.distractors) if isinstance(episode, WorldEpisode) and \
                episode.distractors else None
            count = min(len(episode.time), len(episode.follower_path), len(episode.target_path))
            if distractors is not None:
                count = min(count, len(distractors))
                distractors = distractors[:count]
            title = (f"{policy}, episode {index}: lost ({episode.lost_reason}) at {episode.time[count - 1]:.1f} s, "
                     f"standoff {episode.standoff:.2f} m")
            path = loss_picture_path(folder, policy, index)
            plot_loss(path, room.half, room.obstacles, np.asarray(episode.time[:count]),
                      np.asarray(episode.follower_path[:count]), np.asarray(episode.target_path[:count]),
                      distractors, title)
            written.append(path)
    return written
