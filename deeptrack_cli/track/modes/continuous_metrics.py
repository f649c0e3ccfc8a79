"""Continuous-following figures, in the active-tracking benchmarks' conventions.

Per episode: success (kept to the end), time tracked, the mean distance error |d - d*| and
bearing error |b| over the ticks while tracked, the dense reward of AD-VAT / D-VAT summed
over those ticks, r = 1 - |d - d*| / d_max - |b| / b_max clipped at -1 (d_max: the distance
band, band * d*; b_max: half the camera's field of view, so r reaches 0 at the edge of the
band or of the image and a loss ends the return), whether the robots touched, the frames in
which the target was not visible, and the real-time factor.
"""

from __future__ import annotations

import numpy as np

from deeptrack_cli.envs.episode import ServoEpisode, tracking_reward

METRICS = ("success", "time_tracked_s", "distance_error_m", "bearing_error_deg", "reward", "reward_per_step",
           "collision", "invisible_frames", "real_time_factor")


def step_rewards(episode: ServoEpisode, distance_band: float, hfov_deg: float) -> np.ndarray:
    return tracking_reward(episode.distance, episode.bearing, episode.standoff, distance_band, hfov_deg)


def episode_metrics(episode: ServoEpisode, distance_band: float, hfov_deg: float, wall_seconds: float) -> dict:
    tracked = len(episode.time) - (1 if episode.lost_reason else 0)  # the losing tick is not tracked
    tracked = max(tracked, 1)
    d = np.asarray(episode.distance[:tracked])
    b = np.asarray(episode.bearing[:tracked])
    rewards = step_rewards(episode, distance_band, hfov_deg)[:tracked]
    simulated = episode.time[-1]
    return {
        "success": float(episode.lost_reason is None),
        "time_tracked_s": float(episode.lost_time if episode.lost_reason else simulated),
        "distance_error_m": float(np.mean(np.abs(d - episode.standoff))),
        "bearing_error_deg": float(np.degrees(np.mean(np.abs(b)))),
        "reward": float(rewards.sum()),
        "reward_per_step": float(rewards.mean()),
        "collision": float(episode.lost_reason == "collision"),  # the follower touched the target, or anything
        "invisible_frames": int(np.sum(~np.asarray(episode.visible))),
        "real_time_factor": float(simulated / wall_seconds) if wall_seconds > 0 else float("nan"),
        "lost_reason": episode.lost_reason or "",
        "standoff_m": float(episode.standoff),
        "relocations": int(episode.relocations),
    }

